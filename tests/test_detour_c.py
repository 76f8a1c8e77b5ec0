"""The onboard wall detour (codegen/flight/quadcbf_detour.c) against its specification
(quadcbf_detour.h; docs/mpc.md, "Wall detour"), as the flight library's build compiles it
(the cffi core group)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from harness.generated import library


def detour_lib():
    """(ffi, lib) of the core group, which holds the detour."""
    ffi, lib, _ = library()
    return ffi, lib


def new_passing():
    ffi, _ = detour_lib()
    return ffi.new("quadcbf_detour_passing *")


def passing_groups(passing) -> dict:
    """{key: (origin, direction, side)} of a passing struct."""
    out = {}
    for g in passing.group[0:passing.count]:
        out[tuple(g.ids[0:g.n_ids])] = (tuple(g.origin), tuple(g.direction), g.side)
    return out


def _ptr(ffi, ctype, a):
    return ffi.NULL if a is None else ffi.cast(ctype, ffi.from_buffer(a))


def detour(ref, centres, axes, travel="auto", passing=None, ids=None, ahead=None,
           out=None):
    """quadcbf_wall_detour on numpy arrays: (out, return code). travel "auto":
    ref[-1] − ref[0], as both callers pass it; None: held."""
    ffi, lib = detour_lib()
    ref = np.ascontiguousarray(ref, dtype=float).reshape(-1, 2)
    centres = np.ascontiguousarray(centres, dtype=float).reshape(-1, 2)
    axes = np.ascontiguousarray(axes, dtype=float).reshape(-1, 2)
    if isinstance(travel, str):
        travel = ref[-1] - ref[0]
    travel = None if travel is None else np.ascontiguousarray(travel, dtype=float)
    ahead = None if ahead is None else np.ascontiguousarray(ahead, dtype=float).reshape(-1, 2)
    ids = None if ids is None else np.ascontiguousarray(ids, dtype=np.intc)
    out = np.empty_like(ref) if out is None else out
    rc = lib.quadcbf_wall_detour(
        _ptr(ffi, "double *", ref), len(ref), _ptr(ffi, "double *", ahead),
        0 if ahead is None else len(ahead), _ptr(ffi, "double *", centres),
        _ptr(ffi, "double *", axes), _ptr(ffi, "int *", ids), len(centres),
        _ptr(ffi, "double *", travel), passing if passing is not None else ffi.NULL,
        _ptr(ffi, "double *", out))
    return out, rc


def level(points, centres, axes) -> np.ndarray:
    """Σ ((p − c)/a)² of each point for each ellipse: (points, ellipses)."""
    return (((np.asarray(points)[:, None, :] - centres) / axes) ** 2).sum(axis=-1)


def bits(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=float).view(np.int64)


def line(start, stop, n) -> np.ndarray:
    return np.linspace(start, stop, n)


MARGIN = 0.1  # the keep-outs below are the discs grown by it, as the callers grow them
# A polygon of 64 samples lies inside its ellipse by at most a(1 − cos π/64) ≈ 0.0012 a: a
# hull edge can cut that far into a grown keep-out, never into the disc within it.


def wall(z_values, x=5.0, r=1.0):
    """Discs of radius r at (x, z) for each z, and their keep-outs grown by MARGIN."""
    centres = np.array([[x, z] for z in z_values], dtype=float)
    radii = np.full((len(centres), 2), r)
    return centres, radii, radii + MARGIN


# --- the table ------------------------------------------------------------------------

def test_unit_table_is_cos_sin_of_2pi_k_over_64():
    _, lib = detour_lib()
    for k in range(64):
        a = k * (2 * math.pi / 64)
        for got, want in zip(lib.quadcbf_detour_unit[k], (math.cos(a), math.sin(a))):
            assert abs(got - want) <= 1e-16  # within an ulp of 1 (and exact at 0, ±1)
    assert tuple(lib.quadcbf_detour_unit[0]) == (1.0, 0.0)
    assert lib.quadcbf_detour_unit[32][0] == -1.0 and lib.quadcbf_detour_unit[48][1] == -1.0


# --- unchanged where nothing is reached -----------------------------------------------

def test_reference_that_enters_no_group_is_unchanged_bit_for_bit():
    ref = np.column_stack([line(0, 10, 15), line(0.3, -0.7, 15)])
    ref[3] = [-0.0, 1e-310]  # a signed zero and a subnormal come back as they went
    centres, _, axes = wall([4.0, 5.5, 7.0])  # a group 3 m beside the reference
    passing = new_passing()
    out, rc = detour(ref, centres, axes, passing=passing)
    assert rc == 0 and passing.count == 0
    assert np.array_equal(bits(out), bits(ref))
    # a lone keep-out on the reference is no group: unchanged too
    out, rc = detour(ref, [[5.0, 0.0]], [[1.1, 1.1]], passing=passing)
    assert rc == 0 and np.array_equal(bits(out), bits(ref))
    # nor are two apart (no overlap), each on the reference
    out, rc = detour(ref, [[3.0, 0.0], [7.0, -0.4]], [[1.1, 1.1]] * 2, passing=passing)
    assert rc == 0 and np.array_equal(bits(out), bits(ref))


def test_group_beyond_the_look_ahead_is_not_reached():
    ref = np.column_stack([line(0, 3, 15), np.zeros(15)])
    ahead = np.column_stack([line(3.2, 6, 30), np.zeros(30)])
    centres, _, axes = wall([-0.8, 0.8], x=9.0)  # across the line, past the look-ahead
    out, rc = detour(ref, centres, axes, ahead=ahead)
    assert rc == 0 and np.array_equal(bits(out), bits(ref))
    out, rc = detour(ref, centres, axes, ahead=np.vstack([ahead, [[8.0, 0.0]]]))
    assert rc == 0 and np.array_equal(bits(out), bits(ref))  # reached, but no point in hull
    far = np.column_stack([line(3.2, 12, 30), np.zeros(30)])  # now it reaches the wall
    passing = new_passing()
    out, rc = detour(ref, centres, axes, ahead=far, passing=passing)
    assert np.array_equal(bits(out), bits(ref))  # the ramp begins past the horizon…
    assert passing.count == 0  # …so nothing moved and nothing is held


# --- through a wall ---------------------------------------------------------------------

@pytest.mark.parametrize("zs, side", [
    ([-1.2, 0.0, 1.2, 2.4], -1),   # reaches further towards +z: passed on −z (nearer)
    ([-2.4, -1.2, 0.0, 1.2], 1),
    ([-2.4, -1.2, 0.0, 1.2, 2.4], 1),  # symmetric: +1 (its reach on +z is not more)
])
def test_straight_reference_through_a_wall_comes_out_outside_and_continuous(zs, side):
    n = 40
    ref = np.column_stack([line(0.0, 10.0, n), np.zeros(n)])
    centres, radii, axes = wall(zs)
    passing = new_passing()
    out, rc = detour(ref, centres, axes, passing=passing)
    assert np.isfinite(out).all()
    moved = (out != ref).any(axis=1)
    assert rc == moved.sum() > 0
    assert (level(out, centres, radii) >= 1.0).all()  # outside every disc
    assert (level(out, centres, axes) >= (1 - 0.0012) ** 2).all()  # and its keep-out, but
    # for the samples' chords
    assert (out[:, 0] == ref[:, 0]).all()  # moved across the line only
    assert (np.sign(out[moved, 1]) == side).all()  # on the nearer side
    step = np.linalg.norm(np.diff(out, axis=0), axis=1)
    assert step.max() <= math.sqrt(2) * (10.0 / (n - 1)) * (1 + 1e-12)  # ramps ≤ 45°
    # the group is being passed, keyed by its members' ids, along the line through ref[0]
    assert passing_groups(passing) == {tuple(range(len(zs))): ((0.0, 0.0), (10.0, 0.0), side)}


def test_sloped_reference_and_ids_key_the_group():
    n = 30
    ref = np.column_stack([line(0.0, 10.0, n), line(0.0, 2.0, n)])
    centres, radii, axes = wall([-0.5, 0.7, 1.9, 3.1])
    ids = [40, 7, 13, 22]
    passing = new_passing()
    out, rc = detour(ref, centres, axes, passing=passing, ids=ids)
    assert rc > 0 and (level(out, centres, radii) >= 1.0).all()
    d = (ref[-1] - ref[0]) / np.linalg.norm(ref[-1] - ref[0])
    assert np.abs((out - ref) @ d).max() < 1e-12  # moved across the line only
    assert list(passing_groups(passing)) == [(7, 13, 22, 40)]


def test_in_place_call_matches():
    ref = np.column_stack([line(0.0, 10.0, 25), np.zeros(25)])
    centres, _, axes = wall([-1.0, 0.2, 1.4])
    ahead = np.column_stack([line(10.4, 20, 50), np.zeros(50)])
    want, rc = detour(ref, centres, axes, ahead=ahead)
    buf = ref.copy()
    got, rc2 = detour(buf, centres, axes, ahead=ahead, travel=ref[-1] - ref[0], out=buf)
    assert rc == rc2 > 0 and np.array_equal(bits(got), bits(want))


# --- passing: the side and the line held -------------------------------------------------

def test_side_and_line_persist_while_passed_and_are_forgotten_after():
    centres, radii, axes = wall([-1.15, 0.0, 1.15])  # symmetric: side +1
    ts = 0.25
    passing = new_passing()
    first = None
    for k in range(60):
        x0 = -4.0 + 0.3 * k
        # the reference drifts to +z as it goes: were the side chosen afresh, −z (where the
        # wall reaches less far from the line) would be nearer after a few steps
        z0 = 0.02 * k
        ref = np.column_stack([x0 + ts * np.arange(15), np.full(15, z0)])
        out, rc = detour(ref, centres, axes, passing=passing)
        held = passing_groups(passing)
        if rc:
            assert list(held) == [(0, 1, 2)]
            line_, direction, side = held[(0, 1, 2)]
            if first is None:
                first = held[(0, 1, 2)]
                assert line_ == tuple(ref[0]) and side == 1
            assert held[(0, 1, 2)] == first  # origin, direction and side kept
            moved = (out != ref).any(axis=1)
            assert (out[moved, 1] > ref[moved, 1]).all()  # still pushed to +z
            assert (level(out, centres, radii) >= 1.0).all()
        else:
            assert held == {}
            if first is not None:
                break  # passed: the group is forgotten
    assert first is not None and k < 59
    # reached afresh now, the side is chosen again from the present line
    ref = np.column_stack([line(0.0, 10.0, 30), np.full(30, 0.5)])
    out, rc = detour(ref, centres, axes, passing=passing)
    assert rc > 0 and passing_groups(passing)[(0, 1, 2)][2] == 1
    ref[:, 1] = -0.5
    quadcbf_reset(passing)
    out, rc = detour(ref, centres, axes, passing=passing)
    assert rc > 0 and passing_groups(passing)[(0, 1, 2)][2] == -1


def quadcbf_reset(passing):
    detour_lib()[1].quadcbf_detour_reset(passing)
    assert passing.count == 0


def test_held_reference_starts_no_detour_but_continues_one():
    ref = np.column_stack([line(0.0, 10.0, 30), np.zeros(30)])
    centres, radii, axes = wall([-1.2, 0.0, 1.2, 2.4])
    passing = new_passing()
    out, rc = detour(ref, centres, axes, travel=None, passing=passing)
    assert rc == 0 and passing.count == 0 and np.array_equal(bits(out), bits(ref))
    for tiny in ([1e-7, 0.0], [0.0, -5e-7], [1e-300, 1e-300], [0.0, 0.0]):  # no travel
        out, rc = detour(ref, centres, axes, travel=tiny, passing=passing)
        assert rc == 0 and passing.count == 0
    want, rc = detour(ref, centres, axes, passing=passing)  # reached, with travel
    assert rc > 0 and passing.count == 1
    held_line = passing_groups(passing)
    hold = np.tile(ref[10], (30, 1))  # now held at a point inside the hull
    got, rc = detour(hold, centres, axes, travel=None, passing=passing)
    assert rc == 30 and np.array_equal(got, np.tile(want[10], (30, 1)))  # moved alike
    assert passing_groups(passing) == held_line


def test_held_end_inside_the_window_is_not_moved_past():
    centres, radii, axes = wall([-1.2, 0.0, 1.2, 2.4], x=5.0)  # back at x = 6.1
    end = np.array([6.6, 0.0])  # past the back, short of where the ramp would return
    ref = np.column_stack([line(0.0, 6.6, 24), np.zeros(24)])
    ahead = np.tile(end, (30, 1))
    out, rc = detour(ref, centres, axes, ahead=ahead)
    assert rc > 0 and np.array_equal(out[-1], end)  # the end is where the ramp lands
    assert (level(out, centres, radii) >= 1.0).all()
    free, _ = detour(ref, centres, axes, ahead=ahead + [[1e-9, 0.0]] * np.arange(30)[:, None])
    assert free[-1, 1] != 0.0  # not held: the same point is taken round
    # an end inside the group is moved (the hull reaches to the group's back)
    ref2 = np.column_stack([line(0.0, 5.0, 24), np.zeros(24)])
    out2, rc2 = detour(ref2, centres, axes, ahead=np.tile(ref2[-1], (30, 1)))
    assert rc2 > 0 and out2[-1, 1] != 0.0 and (level(out2, centres, radii) >= 1.0).all()


@pytest.mark.parametrize("slope, along, back", [
    (0.0, 5.0, 0.35), (0.07, 3.0, 0.86), (0.1, 6.4, 0.15), (-2.76, 5.2, 0.5),
    (-1.85, 8.0, 0.12), (1.32, 4.0, 0.76), (2.98, 3.8, 0.26)])
def test_held_end_on_a_sloped_reference_is_returned_bit_for_bit(slope, along, back):
    """The ramp after ends at the held end: every point held there comes back exactly,
    whatever rounding the line's direction has (also for a held reference being passed).
    (On all but the first of these the end's projection on the line, as computed, lies a
    rounding error inside the hull: taken as the ramp's end, it moved the end by ~1e-16.)"""
    d = np.array([1.0, slope]) / math.hypot(1.0, slope)
    n = np.array([-d[1], d[0]])
    centre = along * d
    centres = centre + np.outer([-1.1, 0.0, 1.1], n) + 0.3 * n
    radii = np.full((3, 2), 0.9)
    end = centre + (0.9 + 0.1 + back) * d  # past the back, before the ramp's return
    ref = np.linspace([0.0, 0.0], end, 20)
    ref[-4:] = end
    ahead = np.tile(end, (40, 1))
    passing = new_passing()
    out, rc = detour(ref, centres, radii + MARGIN, ahead=ahead, passing=passing)
    assert rc > 0 and passing.count == 1
    assert np.array_equal(bits(out[-4:]), bits(ref[-4:]))
    hold = np.tile(end, (20, 1))  # the reference now held there, the group still passed
    out, rc = detour(hold, centres, radii + MARGIN, travel=None, ahead=ahead,
                     passing=passing)
    assert rc == 0 and np.array_equal(bits(out), bits(hold)) and passing.count == 0


# --- degenerate inputs ---------------------------------------------------------------------

def finite_and_counted(out, ref, rc):
    assert rc >= 0 and np.isfinite(out).all()
    assert rc == (out != ref).any(axis=1).sum()


def test_group_to_one_side_of_the_line_is_not_detoured():
    # the path bends into the group, but the line through ref[0] along the travel passes it
    ref = np.column_stack([line(0.0, 10.0, 30), np.zeros(30)])
    ref[15:20, 1] = [0.5, 1.0, 1.5, 1.0, 0.5]
    centres, _, axes = wall([2.6, 3.8], x=5.5, r=1.0)
    passing = new_passing()
    out, rc = detour(ref, centres, axes, passing=passing)
    assert rc == 0 and passing.count == 0 and np.array_equal(bits(out), bits(ref))


@pytest.mark.parametrize("case", ["coincident", "coincident-sizes", "collinear-on-line",
                                  "touching-line", "point-on-line", "32-in-one",
                                  "all-one-side", "tiny-axes", "huge", "ref-on-centre"])
def test_degenerate_inputs_give_finite_output(case):
    n_ref = 20
    ref = np.column_stack([line(0.0, 10.0, n_ref), np.zeros(n_ref)])
    if case == "coincident":
        centres, axes = np.tile([5.0, 0.0], (4, 1)), np.full((4, 2), 1.1)
    elif case == "coincident-sizes":
        centres, axes = np.tile([5.0, 0.0], (4, 1)), np.array([[1.1, 1.1], [0.5, 0.7],
                                                               [1.1, 1.1], [2.0, 0.3]])
    elif case == "collinear-on-line":  # a row along the reference: symmetric about it
        centres, axes = np.column_stack([line(3.0, 7.0, 6), np.zeros(6)]), np.full((6, 2), 1.1)
    elif case == "touching-line":  # the group's samples reach the line exactly
        centres, axes = np.array([[5.0, 1.0], [6.0, 1.0]]), np.full((2, 2), 1.0)
    elif case == "point-on-line":  # a ref point exactly on a hull vertex
        centres, axes = np.array([[5.0, 0.0], [5.0, 1.0]]), np.full((2, 2), 1.0)
        ref[10] = [4.0, 0.0]
    elif case == "32-in-one":
        centres = np.column_stack([np.full(32, 5.0), line(-12.4, 12.4, 32)])
        axes = np.full((32, 2), 0.9)
    elif case == "all-one-side":
        centres, axes = np.column_stack([line(3.0, 7.0, 8), np.full(8, 3.0)]), np.full((8, 2), 1.1)
    elif case == "tiny-axes":
        centres = np.array([[5.0, 0.0], [5.0, 1e-7], [5.0 + 1e-12, 0.0]])
        axes = np.array([[1e-6, 1e-6], [1e-6, 2e-6], [1e-300, 1e-300]])
    elif case == "huge":
        ref *= 1e4
        centres, axes = np.array([[5e4, -3e3], [5e4, 3e3]]), np.full((2, 2), 5e3)
    else:  # ref points on the keep-outs' centres
        centres, axes = np.array([[ref[5, 0], 0.0], [ref[6, 0], 0.0]]), np.full((2, 2), 0.6)
    passing = new_passing()
    for _ in range(3):  # and again, passing what was held
        out, rc = detour(ref, centres, axes, passing=passing)
        finite_and_counted(out, ref, rc)
        assert passing.count <= 1
    if case == "32-in-one":
        assert rc > 0 and (level(out, centres, axes - MARGIN) >= 1.0).all()
    if case in ("all-one-side", "touching-line"):
        assert rc == 0
    if case == "collinear-on-line":
        assert rc > 0 and (out[:, 1] >= 0).all()  # the tie goes to +1


def test_sixteen_groups_fill_passing():
    centres = np.array([[2.0 + 3.0 * k + dz * 0, dz] for k in range(16) for dz in (-0.8, 0.8)])
    axes = np.full((32, 2), 1.0)
    ref = np.column_stack([line(0.0, 50.0, 48), np.zeros(48)])
    passing = new_passing()
    out, rc = detour(ref, centres, axes, passing=passing, ids=np.arange(100, 132))
    finite_and_counted(out, ref, rc)
    assert passing.count == 16 and rc > 0
    assert (level(out, centres, axes - MARGIN) >= 1.0).all()


def test_refused_inputs_leave_out_as_ref_and_passing_as_it_was():
    _, lib = detour_lib()
    ref = np.column_stack([line(0.0, 10.0, 10), np.zeros(10)])
    centres, _, axes = wall([-0.6, 0.6])
    passing = new_passing()
    detour(ref, centres, axes, passing=passing)
    assert passing.count == 1
    before = passing_groups(passing)
    E = lib.QUADCBF_DETOUR_EINVAL
    bad = [dict(centres=[[np.nan, 0.0], [5.0, 0.6]]), dict(axes=[[1.1, 1.1], [0.0, 1.1]]),
           dict(axes=[[1.1, 1.1], [-1.0, 1.1]]), dict(travel=[np.inf, 0.0]),
           dict(ids=[3, 3]), dict(centres=[[2e6, 0.0], [5.0, 0.6]]),
           dict(ahead=[[np.nan, 0.0]])]
    for b in bad:
        args = dict(centres=centres, axes=axes) | b
        ref_in = ref.copy()
        out, rc = detour(ref_in, args.pop("centres"), args.pop("axes"), passing=passing, **args)
        assert rc == E and np.array_equal(out, ref) and passing_groups(passing) == before
    ref_bad = ref.copy()
    ref_bad[3, 1] = np.nan
    out, rc = detour(ref_bad, centres, axes, passing=passing, travel=[10.0, 0.0])
    assert rc == E and passing_groups(passing) == before
    ffi = detour_lib()[0]
    too_many = np.zeros((lib.QUADCBF_OBSTACLES_MAX + 1, 2))
    out, rc = detour(ref, too_many, too_many + 1, passing=passing)
    assert rc == E
    out, rc = detour(np.zeros((lib.QUADCBF_DETOUR_REF_MAX + 1, 2)), centres, axes)
    assert rc == E
    corrupt = new_passing()
    corrupt.count = lib.QUADCBF_DETOUR_GROUPS_MAX + 1
    assert detour(ref, centres, axes, passing=corrupt)[1] == E
    corrupt.count, corrupt.group[0].n_ids, corrupt.group[0].side = 1, 2, 0
    assert detour(ref, centres, axes, passing=corrupt)[1] == E
    assert lib.quadcbf_wall_detour(ffi.NULL, 1, ffi.NULL, 0, ffi.NULL, ffi.NULL, ffi.NULL, 0,
                                   ffi.NULL, ffi.NULL, ffi.NULL) == E


# --- properties over random discs ---------------------------------------------------------

@st.composite
def walls(draw):
    """A chain of 2–10 overlapping discs (one group) across or near a straight reference."""
    n = draw(st.integers(2, 10))
    x0 = draw(st.floats(3.0, 7.0))
    z0 = draw(st.floats(-3.0, 3.0))
    heading = draw(st.floats(-math.pi, math.pi))
    centres, radii = [], []
    for i in range(n):
        r = draw(st.floats(0.3, 1.5))
        if i:
            gap = draw(st.floats(0.2, 0.95)) * (r + radii[-1])  # overlaps the last
            heading += draw(st.floats(-0.6, 0.6))
            x0, z0 = x0 + gap * math.cos(heading), z0 + gap * math.sin(heading)
        centres.append([x0, z0])
        radii.append(r)
    return np.array(centres), np.repeat(np.array(radii)[:, None], 2, axis=1)


@given(walls(), st.floats(-0.4, 0.4), st.integers(5, 48), st.booleans())
def test_property_one_group_detoured_outside_continuous_and_across(wall_, slope, n_ref,
                                                                  ellipse):
    centres, radii = wall_
    if ellipse:  # the MPC-CBF's aspect
        radii = radii * [5 / 3, 1.0]
    axes = radii + MARGIN
    ref = np.column_stack([line(0.0, 12.0, n_ref), slope * line(0.0, 12.0, n_ref)])
    passing = new_passing()
    out, rc = detour(ref, centres, axes, passing=passing)
    finite_and_counted(out, ref, rc)
    assert (level(out, centres, radii) >= 1.0 - 1e-12).all()  # no point in any disc
    d = (ref[-1] - ref[0]) / np.linalg.norm(ref[-1] - ref[0])
    n = np.array([-d[1], d[0]])
    shift = (out - ref) @ n
    assert np.abs((out - ref) @ d).max() <= 1e-9  # across the line only
    moved = (out != ref).any(axis=1)
    if moved.any():  # all to one side, the side held
        side = passing_groups(passing)[tuple(range(len(centres)))][2]
        assert (np.sign(shift[moved]) == side).all()
    spacing = 12.0 * math.hypot(1, slope) / (n_ref - 1)
    assert np.linalg.norm(np.diff(out, axis=0), axis=1).max() <= math.sqrt(2) * spacing * (
        1 + 1e-9)
    assert passing.count == int(moved.any())
    # far from the reference the same wall leaves it as it was, bit for bit
    away, rc_away = detour(ref, centres + [0.0, 40.0], axes)
    assert rc_away == 0 and np.array_equal(bits(away), bits(ref))


@given(st.lists(st.tuples(st.floats(-2, 12), st.floats(-4, 4), st.floats(0.2, 2.0),
                          st.floats(0.2, 2.0)), min_size=0, max_size=32),
       st.lists(st.tuples(st.floats(-5, 15), st.floats(-5, 5)), min_size=1, max_size=48),
       st.integers(0, 96), st.booleans())
def test_property_any_discs_any_path_is_finite_and_counted(discs, pts, n_ahead, held):
    centres = np.array([[x, z] for x, z, _, _ in discs]).reshape(-1, 2)
    axes = np.array([[a, b] for _, _, a, b in discs]).reshape(-1, 2)
    ref = np.array(pts, dtype=float)
    ahead = np.tile(ref[-1], (n_ahead, 1)) if n_ahead else None
    passing = new_passing()
    for _ in range(2):
        out, rc = detour(ref, centres, axes, travel=None if held else "auto",
                         passing=passing, ahead=ahead)
        finite_and_counted(out, ref, rc)
        assert passing.count <= len(discs) // 2
        if held:
            assert rc == 0 and passing.count == 0


# --- the callers' helpers --------------------------------------------------------------------

def test_static_selection_rule():
    ffi, lib = detour_lib()
    # slot rows x z vx vz ax az r active; span 1.5 s, margin 0.1 m
    rows = np.array([[0, 0, 0, 0, 0, 0, 1, 1],
                     [0, 0, 0.066, 0, 0, 0, 1, 1],      # 0.099 m: static
                     [0, 0, 0.0, 0.067, 0, 0, 1, 1],    # 0.1005 m: moving
                     [0, 0, 0, 0, 0.08, 0.0, 1, 1],     # ½·0.08·2.25 = 0.09 m: static
                     [0, 0, 0.03, 0.04, 0.0, 0.05, 1, 1],  # 0.075 + 0.05625: moving
                     [0, 0, 1e-12, 0, 0, 0, 1, 1],
                     [0, 0, np.nan, 0, 0, 0, 1, 1],     # not finite: not static
                     [0, 0, 0, 0, np.inf, 0, 1, 1]], dtype=float)
    index = ffi.new("int[]", len(rows))
    base = ffi.from_buffer("double[]", rows)
    k = lib.quadcbf_detour_static(base + 2, base + 4, 8, len(rows), 1.5, 0.1, index)
    assert list(index[0:k]) == [0, 1, 3, 5]
    assert lib.quadcbf_detour_static(base + 2, base + 4, 8, 0, 1.5, 0.1, ffi.NULL) == 0


def test_along_window():
    ffi, lib = detour_lib()
    out = ffi.new("double[6]")
    lib.quadcbf_detour_along([1.0, 2.0, 1.5, 1.0], 3.0, 0.1, 3.04, out)
    assert list(out) == pytest.approx([1.2, 1.6, 5.0, -10.0, 0.0, 0.0], abs=1e-12)
    assert out[4] == 0.0 and out[5] == 0.0
    lib.quadcbf_detour_along([1.0, 2.0, 1.5, 1.0], 3.0, 0.1, 3.0, out)
    assert list(out)[:2] == [1.0, 2.0]

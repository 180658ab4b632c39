"""References: analytic derivatives, the paper's T_D1/T_D2, formation offsets, spec errors."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from usv_mj.guidance import (Circle, Lemniscate, Line, Offset, PaperTD1, PaperTD2, Waypoints)
from kinds import make_reference
from usv_mj.specs import SpecError

_H = 1e-4          # [s] central-difference step
_ATOL_FD = 1e-5    # central differences, O(h^2 * third derivative) with derivatives <~ 1
_WAYPOINTS = {"kind": "waypoints", "times": [0, 10, 20, 30, 40],
              "points": [[0, 0], [5, 0], [8, 4], [4, 8], [0, 5]]}
SPECS = [
    {"kind": "paper_td1"}, {"kind": "paper_td2"},
    {"kind": "circle", "radius": 5.0, "speed": 0.5, "center": [1, 2]},
    {"kind": "circle", "radius": 3.0, "speed": -0.4},
    {"kind": "lemniscate", "size": 6.0, "period": 50.0},
    {"kind": "line", "start": [1, -1], "heading": 0.7, "speed": 0.3},
    _WAYPOINTS,
    {**_WAYPOINTS, "headings": [0, 0.5, 1.5, 2.5, 3.0], "bc": "natural"},
    {"kind": "offset", "reference": {"kind": "circle"}, "offset": [-2, 1.5], "frame": "heading"},
    {"kind": "offset", "reference": {"kind": "paper_td1"}, "offset": [3, 0]},
]


def _fd(ref, t):
    """Central differences of rows 0 and 1 (heading unwrapped across the step)."""
    lo, hi = ref.sample(t - _H), ref.sample(t + _H)
    d = (hi - lo) / (2 * _H)
    d[0, 2] = np.angle(np.exp(1j * (hi[0, 2] - lo[0, 2]))) / (2 * _H)
    return d[0], d[1]


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: s["kind"] + ("_" + s.get("frame", "") if "frame" in s else ""))
@settings(max_examples=25, deadline=None)
@given(t=st.floats(0.3, 39.7))
def test_derivatives_are_consistent(spec, t):
    ref = make_reference(spec)
    if spec["kind"] == "waypoints" and np.min(np.abs(t - np.array(spec["times"]))) < 2 * _H:
        return  # psi_d'' of a cubic spline jumps at the knots
    sample = ref.sample(t)
    assert sample.shape == (3, 3) and np.all(np.isfinite(sample))
    d0, d1 = _fd(ref, t)
    np.testing.assert_allclose(sample[1], d0, atol=_ATOL_FD * max(1, np.abs(sample[1]).max()))
    np.testing.assert_allclose(sample[2], d1, atol=10 * _ATOL_FD * max(1, np.abs(sample[2]).max()))


@pytest.mark.parametrize("spec", SPECS[:7], ids=lambda s: s["kind"])
def test_vectorised_sampling_matches_scalar(spec):
    ref = make_reference(spec)
    t = np.linspace(0, 35, 7)
    np.testing.assert_array_equal(ref.sample(t), np.stack([ref.sample(x) for x in t]))


def test_paper_references_at_zero_do_not_match_table5():
    """Sec. 4 prints T_D1 and T_D2; their values at t = 0 are not Table 5's eta_d(0)."""
    np.testing.assert_allclose(PaperTD1().sample(0.0)[0], [0.0, 2.0, 2.0])
    np.testing.assert_allclose(PaperTD2().sample(0.0)[0], [0.0, 0.0, 0.0])
    assert not np.allclose(PaperTD1().sample(0.0)[0], [0.0, 10.0, 0.0])  # Table 5, Fig. 7
    assert not np.allclose(PaperTD2().sample(0.0)[0], [4.0, 0.0, 0.0])   # Table 5, Fig. 10


def test_circle_keeps_radius_speed_and_tangent_heading():
    ref = Circle(radius=4.0, speed=0.8, center=(1.0, -2.0))
    s = ref.sample(np.linspace(0, 60, 101))
    np.testing.assert_allclose(np.hypot(s[:, 0, 0] - 1.0, s[:, 0, 1] + 2.0), 4.0, rtol=1e-12)
    np.testing.assert_allclose(np.hypot(s[:, 1, 0], s[:, 1, 1]), 0.8, rtol=1e-12)
    np.testing.assert_allclose(np.cos(s[:, 0, 2]) * s[:, 1, 1] - np.sin(s[:, 0, 2]) * s[:, 1, 0], 0.0, atol=1e-12)


def test_line_and_lemniscate_closed_forms():
    s = Line(start=(1, 2), heading=np.pi / 2, speed=0.5).sample(4.0)
    np.testing.assert_allclose(s[0], [1, 4, np.pi / 2], atol=1e-12)
    lem = Lemniscate(size=5, period=40).sample(np.linspace(0, 40, 400))
    assert np.hypot(lem[:, 1, 0], lem[:, 1, 1]).min() > 0.1  # never stops: tangent heading defined
    np.testing.assert_allclose(lem[:, 0, 1], 0.5 * 5 * np.sin(2 * 2 * np.pi / 40 * np.linspace(0, 40, 400)), atol=1e-12)


def test_waypoints_pass_through_points_at_their_times_and_hold_after():
    ref = make_reference(_WAYPOINTS)
    for time, point in zip(_WAYPOINTS["times"], _WAYPOINTS["points"]):
        np.testing.assert_allclose(ref.sample(time)[0, :2], point, atol=1e-12)
    after = ref.sample(55.0)
    np.testing.assert_allclose(after[0, :2], _WAYPOINTS["points"][-1], atol=1e-12)
    np.testing.assert_array_equal(after[1:], 0.0)
    np.testing.assert_allclose(ref.sample(0.0)[1, :2], 0.0, atol=1e-12)  # clamped


def test_heading_frame_offset_is_a_rigid_formation_slot():
    leader = Circle(radius=6.0, speed=0.6)
    slot = Offset(leader, (-2.0, 1.0), frame="heading")
    t = np.linspace(0, 60, 61)
    a, b = leader.sample(t), slot.sample(t)
    c, s = np.cos(a[:, 0, 2]), np.sin(a[:, 0, 2])
    rel = b[:, 0, :2] - a[:, 0, :2]
    body = np.stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]], -1)
    np.testing.assert_allclose(body, np.broadcast_to([-2.0, 1.0], body.shape), atol=1e-12)
    np.testing.assert_array_equal(b[:, :, 2], a[:, :, 2])


@pytest.mark.parametrize("spec, match", [
    ({"kind": "spiral"}, r"reference.kind = 'spiral': unknown reference kind; expected one of alos, circle, ilos, lemniscate"),
    ({}, r"reference.kind: missing; expected one of alos, circle"),
    ({"kind": "circle", "radius": -1.0}, r"reference.radius = -1.0"),
    ({"kind": "circle", "radius": 2.0, "sped": 1.0}, r"reference.sped: unknown key"),
    ({"kind": "waypoints", "times": [0, 0], "points": [[0, 0], [1, 1]]}, r"reference.times"),
    ({"kind": "offset", "reference": {"kind": "nope"}, "offset": [1, 0]}, r"reference.reference.kind = 'nope'"),
    ({"kind": "offset", "reference": {"kind": "line"}, "offset": [1, 0], "frame": "body"}, r"reference.frame = 'body'"),
])
def test_bad_specs_name_the_key_and_value(spec, match):
    with pytest.raises(SpecError, match=match):
        make_reference(spec)


def _nested_stack(rows):
    """guidance._stack as it was: nested np.stack of broadcast views (the reference)."""
    rows = [np.broadcast_arrays(*r) for r in rows]
    shape = np.broadcast_shapes(*(a.shape for r in rows for a in r))
    return np.stack([np.stack([np.broadcast_to(a, shape) for a in r], -1) for r in rows], -2)


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: s["kind"])
def test_samples_are_the_nested_stack_bit_for_bit(spec, monkeypatch):
    """_stack writes each row into its slot; every reference samples the same bits (and dtype)
    as with the nested np.stack, at one time, a (T,) and a (2, T) array of times."""
    import usv_mj.guidance as guidance
    times = [3.7, 0.0, np.linspace(0.0, 40.0, 41), np.linspace(0.0, 40.0, 20).reshape(2, 10)]
    fast = [make_reference(spec).sample(t) for t in times]
    monkeypatch.setattr(guidance, "_stack", _nested_stack)
    slow = [make_reference(spec).sample(t) for t in times]
    for a, b in zip(fast, slow):
        assert a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b)

"""LOS guidance: geometry on known paths, and ILOS removing the steady offset plain LOS leaves in a
cross current (CyberShip II on its two propellers, scenarios/cybership2_los_current.toml)."""
import numpy as np
import pytest

from tests.kinds import make_reference
from usv_mj import scenario
from usv_mj.los import LOSGuidance, path_errors, polyline, spline_path
from usv_mj.registry import REFERENCES
from usv_mj.sim import Simulation

_ATOL = 1e-12  # m, rad: closed forms evaluated in float64


def _observe(guidance, x, y, t=0.0):
    guidance.observe(t, np.array([[x, y, 0.0]]), np.zeros((1, 3)))
    return guidance.internals["along_track"][0], guidance.internals["cross_track"][0]


def test_cross_track_sign_and_magnitude_on_a_straight_path():
    g = make_reference({"kind": "los", "waypoints": [[0, 0], [10, 0]], "lookahead": 2.0})
    along, cross = _observe(g, 3.0, 2.0)
    assert (along, cross) == pytest.approx((3.0, 2.0), abs=_ATOL)   # y_e > 0: left (port) of the path
    assert g.sample(0.0)[0, 2] == pytest.approx(-np.arctan(2.0 / 2.0), abs=_ATOL)  # steer back: pi_p - atan(y_e/Delta)
    _, cross = _observe(g, 3.0, -0.5)
    assert cross == pytest.approx(-0.5, abs=_ATOL)


def test_cross_track_on_a_diagonal_path_and_the_los_point():
    path = polyline([[0, 0], [10, 10]])
    x_e, y_e = path_errors(path, 0, (0.0, 1.0))
    assert (x_e, y_e) == pytest.approx((np.sqrt(0.5), np.sqrt(0.5)), abs=_ATOL)
    g = LOSGuidance(path, lookahead=1.5, speed=0.3)
    _observe(g, 0.0, 1.0)
    row = g.sample(0.0)
    # the desired position is the vessel's projection on the path: [0.5, 0.5]
    assert row[0, :2] == pytest.approx(np.array([0.5, 0.5]), abs=1e-12)
    assert row[0, 2] == pytest.approx(np.pi / 4 - np.arctan(np.sqrt(0.5) / 1.5), abs=_ATOL)
    assert np.hypot(*row[1, :2]) == pytest.approx(0.3)


def test_segments_switch_and_offsets_shift_the_path_left():
    g = make_reference({"kind": "los", "waypoints": [[0, 0], [10, 0], [10, 10]], "lookahead": 1.0,
                        "acceptance": 1.0})
    along, cross = _observe(g, 9.5, 0.2)       # within the acceptance distance: the second leg is active
    assert g.segment == 1
    assert (along, cross) == pytest.approx((10.0 + 0.2, 0.5), abs=_ATOL)
    lane = polyline([[0, 0], [10, 0], [10, 10]]).offset(1.0)
    np.testing.assert_allclose(lane.points, [[0, 1], [9, 1], [9, 10]], atol=1e-12)   # mitred corner


def test_a_spline_path_passes_through_its_waypoints():
    pts = np.array([[0.0, 0.0], [5.0, 2.0], [10.0, 0.0]])
    path = spline_path(pts)
    for p in pts:
        assert np.min(np.hypot(*(path.points - p).T)) < 1e-9 + 0.1   # a dense sample within 0.1 m


def _run(kind, gain):
    sc = scenario.load("cybership2_los_current")
    v = sc.vessels[0]
    table = {"kind": kind, "waypoints": [[0.0, 0.0], [200.0, 0.0]], "lookahead": 2.0, "speed": 0.3}
    if gain is not None:
        table["gain"] = gain
    r = Simulation(sc.with_vessels([v.replace(reference=REFERENCES.parse(table, "reference"))])).run()
    assert r.status == "ok"
    t, ye = r.arrays["t"], r.arrays["cross_track"][:, 0, 0]
    return ye[t > t[-1] - 30.0]


@pytest.mark.slow
def test_ilos_removes_the_cross_track_offset_plain_los_leaves_in_a_current():
    los = _run("los", None)
    ilos = _run("ilos", 0.05)
    alos = _run("alos", 0.005)
    # measured: LOS y_e = 0.328 m steady (= Delta tan(beta), crab angle beta = 9.3 deg);
    # ILOS max |y_e| over the last 30 s (220-250 s) = 1.5e-3 m; ALOS 0.023 m, still decaying (gamma small)
    assert np.ptp(los) < 0.01 and 0.25 < np.mean(los) < 0.40
    assert np.max(np.abs(ilos)) < 0.01
    assert np.max(np.abs(alos)) < 0.05


def test_each_vessel_is_guided_by_its_own_measured_state():
    sc = scenario.load("cybership2_los_formation")
    r = Simulation(sc).run(duration=1.0)
    # every hull starts on its own lane (offsets 0, +2, -2 m): y_e = 0 for each, not the leader's error
    np.testing.assert_allclose(r.arrays["cross_track"][0, :, 0], 0.0, atol=1e-12)
    assert r.arrays["cross_track"].shape[1:] == (3, 1)


@pytest.mark.parametrize("table, message", [
    ({"lookahead": -1.0}, r"vessels\[0\]\.reference\.lookahead = -1\.0: expected a number > 0"),
    ({"waypoints": [[0.0, 0.0], [0.0, 0.0]]}, r"vessels\[0\]\.reference\.waypoints = .*: expected no two consecutive"),
    ({"path": "bezier"}, r"vessels\[0\]\.reference\.path = 'bezier': expected one of 'straight', 'spline'"),
])
def test_bad_guidance_tables_name_the_key(table, message):
    text = scenario.load("cybership2_los_current").text
    base = {"kind": "ilos", "waypoints": [[0.0, 0.0], [10.0, 0.0]], **table}
    with pytest.raises(scenario.ScenarioError, match=message):
        _parse_with(text, base)


def _parse_with(text, table):
    import re
    inline = "{ " + ", ".join(f"{k} = {_toml(v)}" for k, v in table.items()) + " }"
    return scenario.parse(re.sub(r"^reference = .*$", f"reference = {inline}", text, flags=re.M), "s.toml")


def _toml(v):
    if isinstance(v, str):
        return f'"{v}"'
    return repr(v).replace("(", "[").replace(")", "]")

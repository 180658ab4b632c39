"""Issue 12's claims about the reproduction, pinned within ~10x of what is measured.

Items 1-2: the paper's formation without a force limit and the far start, through the public
path (`usv_mj.reproduction`: the bundled scenario's text edited, `scenario.load`, `Simulation`);
numbers from `scripts/measure_issue12.py`. Item 6: what the buildable `ftdo`'s accuracy owes to
its linear and fractional parts. Item 7: tightened replacements for assertions in
tests/test_observers.py (oracle convergence 5e-3 vs a measured 1.7e-6; default-observer RMS 0.10
vs 0.0084), which the lead deletes there when merging.
"""
import numpy as np
import pytest

from closed_loop import fleet, simulate
from test_observers import _open_loop_run
from usv_mj import reproduction as rp
from kinds import make_controller
from usv_mj.environment.analytic import paper_leader
from usv_mj.guidance import PaperTD1
from usv_mj.observers import FTDOGains
from kinds import make_observer

# --- item 7: observers (measured on this tree, dt = 20 ms; deterministic) --------------------

_ORACLE_MAX_ERR = 1e-5   # [m/s^2] measured 1.71e-6 (O(dt^3) trapezoidal residual of eq. 21)
_FTDO_MAX_ERR = 5e-3     # [m/s^2] measured 3.76e-3 (already within 10x: kept)
_REL_RMS_DEFAULT = 0.02  # measured 0.00836 (2.4x margin)
_REL_RMS_PAPER_MIN = 0.4  # measured 0.645: the paper's gains lag (first order, ~2 s time constant)
_FINAL_ERR_DEFAULT = 2e-4  # [m] measured 5.3e-5 at 25 s


@pytest.mark.parametrize("kind, tol", [("ftdo_oracle", _ORACLE_MAX_ERR), ("ftdo", _FTDO_MAX_ERR)])
def test_observer_error_on_a_manoeuvring_hull(kind, tol):
    """Open-loop turn under a constant world-frame disturbance: max |Delta - Delta_hat| after 5 s."""
    run = _open_loop_run(kind)
    err = np.abs(run["delta"] - run["delta_hat"])[run["t"] > 5.0].max()
    assert tol / 10 < err < tol, f"{kind}: max |Delta - Delta_hat| after 5 s = {err:.3e}"


def _leader_rel(observer, t_end=25.0, dt=0.02, t0=5.0):
    """FTFISM on T_D1 under d_leader from rest at the origin, the observer from its spec;
    returns (RMS |Delta - Delta_hat| / RMS |Delta| over t > t0, the run)."""
    p = fleet(1)
    run = simulate(make_controller({"kind": "ftfism"}, dt=dt, params=p, n=1),
                   make_observer(observer, dt=dt, params=p, n=1), [PaperTD1()], params=p,
                   eta0=[[0.0, 0.0, 0.0]], disturbances=[paper_leader()], t_end=t_end, dt=dt)
    late = run["t"] > t0
    err = run["delta"] - run["delta_hat"]
    return np.sqrt((err[late] ** 2).sum(-1).mean()) / np.sqrt((run["delta"][late] ** 2).sum(-1).mean()), run


def test_default_ftdo_rms_on_d_leader_and_the_paper_gains_lag():
    rel_default, run = _leader_rel({"kind": "ftdo"})
    rel_paper, _ = _leader_rel({"kind": "ftdo_paper"})
    assert _REL_RMS_DEFAULT / 10 < rel_default < _REL_RMS_DEFAULT
    assert _REL_RMS_PAPER_MIN < rel_paper < 1.0
    assert np.linalg.norm(run["eta"][-1, 0, :2] - run["eta_d"][-1, 0, :2]) < _FINAL_ERR_DEFAULT


# --- item 6: the buildable ftdo's accuracy -------------------------------------------------------

_TINY = 1e-9  # a gain that removes its term (FTDOGains wants alpha > 0)


def test_default_ftdo_accuracy_is_not_owed_to_its_fractional_terms_alone():
    """RMS |Delta~| / RMS |Delta| on d_leader (FTFISM on T_D1, dt = 20 ms, t > 5 s): default
    0.00836, linear part only (alpha1 = alpha2 = gamma1 = gamma2 ~ 0) 0.00825, fractional terms
    only (alpha3 = gamma3 ~ 0) 0.00816. The operating |e| = |Phi~_e| is 2e-4 to 2e-3, where
    a1 |e|^0.85 ~ a3 |e| (crossover at 9.7e-5) and g1 |e|^0.7 ~ g3 |e| (9.8e-4): either part
    alone gives the same accuracy; the beta2 terms (dominant above |e| ~ 1e4) play no part."""
    linear = {"alpha1": _TINY, "alpha2": _TINY, "gamma1": _TINY, "gamma2": _TINY}
    fractional = {"alpha3": _TINY, "gamma3": _TINY}
    rel = {}
    for name, override in (("default", {}), ("linear", linear), ("fractional", fractional)):
        FTDOGains(**override)  # valid gains
        rel[name] = _leader_rel({"kind": "ftdo", **override})[0]
    assert rel["default"] == pytest.approx(0.00836, rel=0.05)
    assert rel["linear"] == pytest.approx(rel["default"], rel=0.05)
    assert rel["fractional"] == pytest.approx(rel["default"], rel=0.05)


# --- items 1-2: the paper's experiments as printed ------------------------------------------

_FORMATION_SETTLE = {"usv1": 4.18, "usv2": 5.31}  # [s] 5 cm band, 100 Hz log (4.177, 5.307 at 1 kHz)
_ATOL_SETTLE = 0.02  # [s] two log samples


def test_paper_formation_without_a_force_limit_converges_without_contact():
    """`paper_fig13_15_formation` without tau_max, 10 s: ok (top
    speed 27.7 m/s), formation settled at 4.18 s and 5.31 s, no contact, separation never
    below the 2.0 m of Table 6's start; peak force 2.76e4 N (usv1, sway). The docs' former claim
    (> 50 m/s within 0.06 s, needing tau_max = 1000 N) is false."""
    s = rp.formation_summary(rp.run_text(rp.formation_text(duration=10.0)))
    assert s["status"] == "ok" and s["t_end"] == pytest.approx(10.0)
    np.testing.assert_allclose(s["top_speed"], [23.66, 27.67, 10.63], atol=0.05)
    assert s["peak_tau"].max() == pytest.approx(2.759e4, rel=1e-3)
    for name, settle in _FORMATION_SETTLE.items():
        m = s["followers"][name]
        assert m["formation_settling_time"] == pytest.approx(settle, abs=_ATOL_SETTLE)
        assert m["formation_final_error"] < 4e-3  # measured 9.3e-5 (usv1), 3.7e-4 m (usv2) at 10 s
    assert s["collisions"] == []
    assert s["min_separation"] == pytest.approx(2.0, abs=1e-6) and s["min_separation_time"] == 0.0


@pytest.mark.slow
@pytest.mark.parametrize("offsets, settle", [(None, (4.18, 5.31)), (rp.MIRRORED_OFFSETS, (4.46, 5.27)),
                                             (rp.TEN_METRE_OFFSETS, (4.84, 5.13))])
def test_paper_formation_without_a_force_limit_full_length(offsets, settle):
    """80 s, as bundled, with mirrored offsets and as a 10 m triangle: all converge to ~3e-8 m
    (measured 2.0e-8 ... 3.7e-8 m) with no contact; the 1000 N limit's collisions and
    19 s / 14 s settling are the limit's doing."""
    s = rp.formation_summary(rp.run_text(rp.formation_text(offsets=offsets)))
    assert s["status"] == "ok" and s["collisions"] == []
    for name, expected in zip(("usv1", "usv2"), settle):
        m = s["followers"][name]
        assert m["formation_settling_time"] == pytest.approx(expected, abs=_ATOL_SETTLE)
        assert m["formation_final_error"] < 3e-7


def test_far_start_converges_under_the_defaults_and_reports_the_envelope():
    """eta0 = [100, -60, 0] (117.7 m off T_D1(0)), ftdo + ftfism, no disturbance: `ok` (a fast
    but finite state is no divergence); |p - p_d| = 2.51e-3 m at 10 s and 2.48e-8 m at 25 s
    (measured); top speed 123 m/s at 0.48 s, peak force 9.8e5 N (100 Hz log). The excursions
    beyond CyberShip II's envelope (vessel.toml: 1 m/s, 8 N, 0.82 N m) are reported, first at
    the log instant they are seen: force and moment at 0 s, speed 19.1 m/s at 0.01 s."""
    result = rp.run_text(rp.far_start_text())
    s = rp.tracking_summary(result)
    assert s["status"] == "ok" and result.diverged is None and result.stopped is None
    assert s["error0"] == pytest.approx(np.hypot(100.0, 62.0), rel=1e-9)  # T_D1(0) = [0, 2]
    assert s["error_at"][10.0] == pytest.approx(2.51e-3, rel=0.05)
    assert s["error_at"][25.0] < 2.5e-7
    first = {e["quantity"]: e for e in result.envelope_excursions}
    assert set(first) == {"speed", "force", "moment"} and len(result.envelope_excursions) == 3
    assert first["speed"]["envelope"] == 1.0 and first["speed"]["t"] == pytest.approx(0.01)
    assert first["speed"]["value"] == pytest.approx(19.06, rel=1e-3)
    assert first["force"]["t"] == 0.0 and first["force"]["envelope"] == 8.0 and first["force"]["value"] > 1e4


def test_far_start_stops_where_the_scenario_asks():
    """`[simulation] max_speed = 50` stops the far start (status `stopped`, not `diverged`) at the
    first log instant with |[u, v]| above 50 m/s (0.05 s, measured), naming the vessel."""
    result = rp.run_text(rp.far_start_text(max_speed=50.0, duration=1.0))
    assert result.status == "stopped" and result.diverged is None
    assert result.stopped.vessel == "usv0" and result.stopped.time == pytest.approx(0.05)
    assert "max_speed = 50 m/s" in str(result.stopped)


def test_a_numerically_exploding_state_is_a_divergence_naming_the_vessel():
    """A PID whose derivative gain makes the 5 ms discrete loop unstable (kd dt / m ~ 2 per step):
    |q'| passes 1e8 (measured 9.5e17 m/s at the 0.01 s log instant) and the run ends `diverged`,
    naming usv0 and the reason."""
    text = (rp._SCENARIOS / "paper_fig10_12_tsm.toml").read_text(encoding="utf-8")
    text = text.replace("timestep = 0.001", "timestep = 0.005").replace("duration = 80.0", "duration = 3.0")
    text = text.replace('controller = { kind = "ftfism" }', 'controller = { kind = "pid", kd = 1.0e4 }')
    result = rp.run_text(text)
    assert result.status == "diverged" and result.stopped is None
    assert result.diverged.vessel == "usv0" and result.diverged.time == pytest.approx(0.01)
    assert str(result.diverged).endswith("non-finite or beyond 1e+08")

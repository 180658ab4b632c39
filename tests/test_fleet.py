"""Formations and fleets in the full MuJoCo loop: convergence to the slots, a head-on collision,
the paper's triangle (Li et al. 2023, Figs. 13-15), determinism, the bundled fleet scenarios."""
import numpy as np
import pytest

from usv_mj import scenario as sc
from usv_mj.formation_metrics import formation_error, formation_metrics
from usv_mj.metrics import min_separation
from usv_mj.sim import Simulation

HULL_LENGTH = 1.255  # m, CyberShip II (models/cybership2/README.md)

_TRIANGLE = """
[simulation]
duration = {duration}
log_rate = 50.0
settle_after = 10.0

[formation]
leader = "usv0"
shape = "triangle"
spacing = 4.0
frame = "{frame}"
source = "{source}"

[[vessels]]
name = "usv0"
eta0 = [-1.0, 1.0, 0.2]
reference = {{ kind = "circle", radius = 25.0, speed = 0.5, center = [0.0, 25.0], phase = -1.5707963267948966 }}
observer = {{ kind = "ftdo" }}
controller = {{ kind = "ftfism" }}
disturbance = {{ kind = "paper_follower" }}

[[vessels]]
name = "usv1"
eta0 = [-4.0, 3.0, 0.0]
observer = {{ kind = "ftdo" }}
controller = {{ kind = "ftfism" }}
disturbance = {{ kind = "paper_follower" }}

[[vessels]]
name = "usv2"
eta0 = [-2.5, -3.0, -0.3]
observer = {{ kind = "ftdo" }}
controller = {{ kind = "ftfism" }}
disturbance = {{ kind = "paper_follower" }}
"""


def _triangle(duration=15.0, frame="leader", source="reference"):
    return sc.parse(_TRIANGLE.format(duration=duration, frame=frame, source=source), "triangle.toml")


class _MeasuredHook(Simulation):
    """The sim.py hook docs/formation.md asks for (a formation with source = "measured" is fed the
    fleet's measured state every control period), added here until sim.py has it. Idempotent if
    sim.py already calls it: observing the same instant twice changes nothing."""

    def step_control(self, t):
        eta, nu = self.state()
        for reference, _ in self.references:
            if hasattr(reference, "observe"):
                reference.observe(t, eta, nu, self.applied_tau(), self.delta_hat)
        return super().step_control(t)


# Measured on this code (docs/formation.md): formation error at 15 s <= 5.5e-8 m (reference,
# world and leader frames) and <= 1.3e-7 m (measured); settling to 5 cm in 2.1-3.8 s.
_TRIANGLE_FINAL_ERROR = 1e-6      # m
_MEASURED_FINAL_ERROR = 1e-6      # m


@pytest.mark.parametrize("frame", ["world", "leader"])
def test_followers_converge_to_their_offsets(frame):
    result = Simulation(_triangle(frame=frame)).run()
    assert result.diverged is None
    f = result.simulation.formation
    err = formation_error(result.arrays["eta"], f)
    assert err[0].max() > 1.0                       # they start well off their slots
    assert err[-1].max() < _TRIANGLE_FINAL_ERROR
    assert len(result.simulation.contacts.events) == 0
    assert min_separation(result.arrays["eta"])[0] > HULL_LENGTH


def test_measured_source_follows_the_actual_leader():
    result = _MeasuredHook(_triangle(source="measured")).run()
    assert result.diverged is None
    report = formation_metrics(result, result.simulation.formation, settle_after=10.0)
    assert report["source"] == "measured"
    finals = [v["formation_final_error"] for v in report["followers"].values()]
    assert max(finals) < _MEASURED_FINAL_ERROR
    # the slots were built from the leader's measured pose, not from its reference
    eta, eta_d = result.arrays["eta"], result.arrays["eta_d"]
    f = result.simulation.formation
    lead = eta[:, 0]
    c, s = np.cos(lead[:, 2]), np.sin(lead[:, 2])
    o = f.offsets[0]
    slot = lead[:, :2] + np.stack([c * o[0] - s * o[1], s * o[0] + c * o[1]], -1)
    np.testing.assert_allclose(eta_d[:, 1, :2], slot, rtol=0, atol=1e-12)


def test_determinism_is_bit_exact():
    a = Simulation(_triangle(duration=2.0)).run().arrays
    b = Simulation(_triangle(duration=2.0)).run().arrays
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_head_on_collision_is_detected_and_stable():
    result = Simulation(sc.load("head_on").with_simulation(duration=22.0)).run()  # contact at 18.7 s
    assert result.diverged is None
    events = result.simulation.contacts.events
    assert len(events) == 1
    (event,) = events
    assert {event["body1"], event["body2"]} == {"usv0", "usv1"}
    # 20 m apart, 1 m/s closing, the bows meet when the centres are one hull length apart
    assert event["t"] == pytest.approx((20.0 - HULL_LENGTH) / 1.0, abs=0.1)
    assert event["impact_speed"] == pytest.approx(1.0, abs=0.05)
    for value in result.arrays.values():
        assert np.all(np.isfinite(value))
    assert np.abs(result.arrays["nu"]).max() < 1.0  # pushing bow to bow, not blowing up
    assert min_separation(result.arrays["eta"])[0] > 0.9 * HULL_LENGTH  # hulls do not pass through


# The paper's triangle saturated at 1000 N (paper_fig13_15_formation_saturated; the paper's law
# without a limit: tests/test_reproduction_claims.py): measured on this code, 80 s: formation error
# <= 6.2e-8 m after 30 s, settling (5 cm) 18.97 s (usv1) and 13.95 s (usv2); at 25 s <= 1.1e-4 m
# (docs/formation.md).
_PAPER_ERROR_25S = 1e-3   # m
_PAPER_ERROR_LATE = 1e-6  # m, after 30 s


def _paper_errors(duration):
    s = sc.load("paper_fig13_15_formation_saturated").with_simulation(duration=duration)
    result = Simulation(s).run()
    assert result.diverged is None
    return result, formation_error(result.arrays["eta"], result.simulation.formation)


def test_paper_formation_converges_short():
    result, err = _paper_errors(25.0)
    assert err[-1].max() < _PAPER_ERROR_25S


@pytest.mark.slow
def test_paper_formation_converges_80s():
    result, err = _paper_errors(80.0)
    t = result.arrays["t"]
    assert err[t >= 30.0].max() < _PAPER_ERROR_LATE
    report = formation_metrics(result, result.simulation.formation, settle_after=10.0)
    for name in ("usv1", "usv2"):
        assert report["followers"][name]["formation_settling_time"] < 25.0


@pytest.mark.slow
@pytest.mark.parametrize("name, spacing", [("fleet_v25", 3.0), ("fleet_grid100", 4.0)])
def test_fleet_runs_to_the_end_without_collisions(name, spacing):
    s = sc.load(name)
    result = Simulation(s).run()
    assert result.diverged is None
    assert result.arrays["t"][-1] == pytest.approx(s.simulation.duration)
    assert result.simulation.contacts.events == []
    # they start up to 0.5 m off their slots (so >= spacing - 1 m apart), then hold the slots
    eta, t = result.arrays["eta"], result.arrays["t"]
    assert min_separation(eta)[0] >= spacing - 1.0
    assert min_separation(eta[t >= 10.0])[0] > 0.99 * spacing
    report = formation_metrics(result, result.simulation.formation, settle_after=s.simulation.settle_after)
    assert max(v["formation_final_error"] for v in report["followers"].values()) < 0.05 * spacing


def test_fleet_v25_smoke():
    s = sc.load("fleet_v25").with_simulation(duration=1.0)
    assert len(s.vessels) == 25
    result = Simulation(s).run()
    assert result.diverged is None and result.simulation.contacts.events == []

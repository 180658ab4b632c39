"""Fossen's heading autopilot and the open-loop propeller schedule on the Otter (MuJoCo plant).

Reference: the same law objects closed around usv_mj.otter_model integrated by scipy's DOP853
(rtol = atol = 1e-12) between control instants (zero-order hold), so the comparison checks the
plant and the hold, and the set-point checks the law.
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from usv_mj import otter_model as om, vessels
from usv_mj.controllers.heading_autopilot import HeadingAutopilot, HeadingAutopilotSpec, ssa
from usv_mj.controllers.propeller_schedule import PropellerSchedule, PropellerScheduleSpec
from usv_mj.coupling6 import OtterPlant
from usv_mj.specs import SpecError, parse

OTTER = vessels.get("otter")
PK = OTTER.hull.packed()
H = 0.02          # s, control period (Fossen's sampleTime)
STEPS = 20        # physics steps of 1 ms per control period
# The bounds; measured over 60 s: 1.7e-11 m, 1.5e-12 rad (scripts/measure_otter.py).
_ATOL_POS, _ATOL_ANG = 1e-6, 1e-6


def _law():
    return HeadingAutopilot(HeadingAutopilotSpec(), heading_deg=-30.0, dt=H, k_pos=OTTER.hull.params.k_pos, l1=OTTER.hull.l1, l2=OTTER.hull.l2)


def _closed_loop_reference(periods):
    law, x, out = _law(), np.zeros(14), []
    law.reset(0.0)
    for k in range(periods):
        n_cmd = law.update(x[5], x[11])
        sol = solve_ivp(lambda t, y: om.dynamics(t, y, n_cmd, PK), (k * H, (k + 1) * H), x, method="DOP853",
                        rtol=1e-12, atol=1e-12)
        x = sol.y[:, -1]
        out.append(x.copy())
    return np.array(out)


def test_heading_autopilot_in_mujoco_matches_the_dop853_closed_loop_and_reaches_the_set_point():
    periods = int(60.0 / H)
    want = _closed_loop_reference(periods)
    plant, law = OtterPlant(OTTER), _law()
    law.reset(0.0)
    got = []
    for _ in range(periods):
        eta, nu = plant.state()
        plant.step(law.update(eta[5], nu[5]), STEPS)
        eta, nu = plant.state()
        got.append(np.r_[eta, nu])
    got = np.array(got)
    np.testing.assert_allclose(got[:, 0:3], want[:, 0:3], rtol=0, atol=_ATOL_POS)
    np.testing.assert_allclose(got[:, 3:6], want[:, 3:6], rtol=0, atol=_ATOL_ANG)
    assert abs(math.degrees(ssa(got[-1, 5] - math.radians(-30.0)))) < 0.01  # measured < 5e-5 deg
    assert np.abs(got[:, 11]).max() < math.radians(5.0)                     # measured 4.43 deg/s


def test_propeller_schedule_is_a_zero_order_hold_and_refuses_bad_rows():
    s = PropellerSchedule(PropellerScheduleSpec(propeller_speed=((0.0, 100.0, 70.0), (40.0, 60.0, 95.0))))
    np.testing.assert_array_equal(s.at(0.0), [100.0, 70.0])
    np.testing.assert_array_equal(s.at(39.999), [100.0, 70.0])
    np.testing.assert_array_equal(s.at(40.0), [60.0, 95.0])
    with pytest.raises(SpecError, match=r"vessels\[0\].controller.propeller_speed\[1\]\[0\] = 0.0: expected a time > 0.0"):
        parse(PropellerScheduleSpec, {"propeller_speed": [[0.0, 1.0, 1.0], [0.0, 2.0, 2.0]]}, "vessels[0].controller")
    with pytest.raises(SpecError, match=r"propeller_speed\[1\] = \[1.0\]: expected \[t, n_1, ..., n_k\]"):
        parse(PropellerScheduleSpec, {"propeller_speed": [[0.0, 1.0, 1.0], [1.0]]}, "c")


def test_pole_placement_gains_are_fossens():
    law = _law()
    assert law.Kp == pytest.approx(41.4 * 2.5 ** 2) and law.Kd == pytest.approx(2 * 2.5 * 41.4 - 41.4)
    assert law.Ki == pytest.approx(0.25 * law.Kp)
    # Allocation inverts T = k_pos n|n| at y = -+0.395 m: commands for a pure surge force are equal.
    law.reset(math.radians(-30.0))
    law.psi_ref = math.radians(-30.0)
    n = law.update(math.radians(-30.0), 0.0)
    assert n[0] == pytest.approx(n[1]) and 2 * OTTER.hull.params.k_pos * n[0] ** 2 == pytest.approx(120.0)

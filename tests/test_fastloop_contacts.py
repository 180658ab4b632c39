"""usv_mj/fastloop_contacts.py: the blocks return to Python only when the touching pairs change,
and usv_mj.monitors.ContactMonitor counts a grinding or bouncing pair as one event."""
from __future__ import annotations

import mujoco
import numpy as np
import pytest

from usv_mj import scenario as sc
from usv_mj.fastloop_contacts import contacts_changed
from usv_mj.monitors import ContactMonitor
from usv_mj.sim import Simulation

_SPHERES = "".join(f"<body name='b{i}' pos='{0.3 * i} 0 0'><freejoint/><geom size='.1'/></body>" for i in range(5))
_MODEL = f"<mujoco><option gravity='0 0 0'/><worldbody>{_SPHERES}</worldbody></mujoco>"


def _pairs(model, data) -> set:
    return {tuple(sorted((int(model.geom_bodyid[c.geom1]), int(model.geom_bodyid[c.geom2]))))
            for c in data.contact[:data.ncon]}


def test_mujoco_keeps_the_contact_array_at_one_address_over_steps_and_resets():
    """The assumption :meth:`ContactMonitor.block_args` rests on (read once per mjData)."""
    model = mujoco.MjModel.from_xml_string(_MODEL)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(3)
    seen = set()
    for k in range(300):
        if k % 100 == 0:
            mujoco.mj_resetData(model, data)
        data.qpos[0::7] = np.arange(5) * 0.3 + rng.uniform(-0.12, 0.12, 5)
        mujoco.mj_forward(model, data)
        if data.ncon:
            seen.add(data.contact.geom1.ctypes.data)
    assert len(seen) == 1


def test_the_compiled_check_says_changed_exactly_when_the_pair_set_changes():
    model = mujoco.MjModel.from_xml_string(_MODEL)
    data = mujoco.MjData(model)
    monitor = ContactMonitor(model)
    rng = np.random.default_rng(11)
    changes = same = 0
    for k in range(400):
        data.time = 0.01 * k
        if k % 3:  # keep some configurations for a few steps: unchanged sets too
            data.qpos[0::7] = np.arange(5) * 0.3 + rng.uniform(-0.12, 0.12, 5) * (k % 7 > 1)
        mujoco.mj_forward(model, data)
        expected = _pairs(model, data) != monitor._touching
        con = monitor.block_args(data)
        assert contacts_changed(con, data.ncon) == expected, k
        changes, same = changes + expected, same + (not expected)
        monitor.update(data)
    assert changes > 50 and same > 50  # both answers were exercised


def test_a_pair_that_bounces_is_one_event_and_one_that_comes_back_later_is_two():
    model = mujoco.MjModel.from_xml_string(_MODEL)
    data = mujoco.MjData(model)
    monitor = ContactMonitor(model)

    def at(t, gap):  # b0 and b1 touching (gap < 0.2) or apart; the others far away
        data.time = t
        data.qpos[0::7] = [0.0, gap, 10.0, 20.0, 30.0]
        mujoco.mj_forward(model, data)
        monitor.update(data)

    for t, gap in [(0.0, 0.19), (0.1, 0.25), (0.2, 0.19), (0.3, 0.25), (0.3 + ContactMonitor.REBOUND + 0.01, 0.19)]:
        at(t, gap)
    assert [e["t"] for e in monitor.events] == [0.0, pytest.approx(0.81)]
    assert monitor.block_args(data)[3][0] == 1 and monitor.touching


@pytest.mark.parametrize("compiled", [True, False])
def test_head_on_returns_to_python_only_when_contacts_change(compiled, monkeypatch):
    """head_on's bows grind for seconds: the compiled loop used to return after every period with a
    contact (1,203 monitor calls in 22 s); now on the touch and the release, with the same events."""
    calls = []
    update = ContactMonitor.update
    monkeypatch.setattr(ContactMonitor, "update", lambda self, data, recorder=None: (
        calls.append(data.time), update(self, data, recorder))[1])
    sim = Simulation(sc.load("head_on").with_simulation(duration=22.0), compiled=compiled)
    sim.run()
    assert len(sim.contacts.events) == 1 and sim.contacts.events[0]["t"] == pytest.approx(18.745, abs=0.01)
    if compiled:
        assert sim.plant_periods > 0 and len(calls) <= 10
    else:
        assert len(calls) > 1000  # the Python loop looks at every period while the hulls touch

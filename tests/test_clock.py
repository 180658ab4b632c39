"""usv_mj/clock.py: MuJoCo's stage timers off by default, the physics unchanged bit for bit."""
from __future__ import annotations

import mujoco
import numba
import numpy as np
import pytest
from numba import types

from usv_mj import clock
from usv_mj.scenario import load
from usv_mj.sim import Simulation


@pytest.fixture
def sim():
    s = Simulation(load("paper_fig10_12_tsm").with_simulation(duration=0.2))
    yield s
    clock.mujoco_timers(False)  # the default of every other test's process


def _steps(sim, n):
    sim.reset()
    sim.step_control(0.0)
    for t in sim.data.timer:
        t.duration, t.number = 0.0, 0
    mujoco.mj_step(sim.model, sim.data, nstep=n)
    return sim.data.qpos.copy(), sim.data.qvel.copy(), sim.data.timer[mujoco.mjtTimer.mjTIMER_STEP]


def test_building_a_simulation_turns_the_timers_off(sim):
    assert mujoco.get_mjcb_time() is clock._CLOCK and not clock.timers_on()
    _, _, step = _steps(sim, 50)
    assert step.number == 50 and step.duration == 0.0


def test_timers_on_and_off_give_the_same_trajectory(sim):
    clock.mujoco_timers(True)
    q_on, v_on, step = _steps(sim, 300)
    assert clock.timers_on() and step.number == 300 and step.duration > 0.0
    clock.mujoco_timers(False)
    q_off, v_off, step = _steps(sim, 300)
    assert step.duration == 0.0
    assert np.array_equal(q_on, q_off) and np.array_equal(v_on, v_off)
    assert not np.array_equal(q_off, sim.model.qpos0)  # the hull moved: the comparison says something


@numba.cfunc(types.float64())
def _users_clock():
    return 42.0


def test_install_keeps_a_timer_callback_the_user_set(monkeypatch):
    previous = mujoco.get_mjcb_time()
    try:
        mujoco.set_mjcb_time(_users_clock.ctypes)
        monkeypatch.setattr(clock, "_decided", False)
        clock.install()
        assert mujoco.get_mjcb_time() is not clock._CLOCK and clock.timers_on()
    finally:
        mujoco.set_mjcb_time(previous)


def test_the_environment_variable_keeps_mujocos_timers(monkeypatch):
    previous = mujoco.get_mjcb_time()
    try:
        mujoco.set_mjcb_time(None)
        monkeypatch.setattr(clock, "_decided", False)
        monkeypatch.setenv(clock.ENV, "1")
        clock.install()
        assert mujoco.get_mjcb_time() is None
        monkeypatch.setattr(clock, "_decided", False)
        monkeypatch.setenv(clock.ENV, "0")
        clock.install()
        assert mujoco.get_mjcb_time() is clock._CLOCK
    finally:
        mujoco.set_mjcb_time(previous)

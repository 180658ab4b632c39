"""The compiled inner loop (usv_mj/fastloop.py) is the Python loop, bit for bit."""
import ctypes

import mujoco
import numpy as np
import pytest

from usv_mj.coupling import _OFFSETS
from usv_mj.scenario import load, parse
from usv_mj.sim import Simulation

_FIELDS = ("eta", "nu", "tau", "tau_cmd", "delta_hat", "eta_d", "s")


def _pair(scenario, duration):
    fast, slow = Simulation(scenario), Simulation(scenario, compiled=False)
    assert fast._compiled_block() is not None, "the compiled loop must apply to this scenario"
    assert slow._compiled_block() is None
    return fast.run(duration), slow.run(duration), fast


@pytest.mark.parametrize("name", ["paper_fig10_12_tsm", "paper_fig07_09_backstepping"])
def test_compiled_loop_is_bit_identical_to_the_python_loop(name):
    a, b, _ = _pair(load(name), 3.0)
    for key in _FIELDS:
        np.testing.assert_array_equal(a.arrays[key], b.arrays[key], err_msg=key)
    np.testing.assert_allclose(a.arrays["delta"], b.arrays["delta"], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(a.total_variation, b.total_variation)  # chattering, every control period
    assert a.total_variation.min() > 0


@pytest.mark.parametrize("controller", ["backstepping", "tsm", "pid"])
def test_compiled_loop_matches_for_every_law_and_observer(controller):
    from usv_mj.compare import variant
    scenario = variant(load("paper_fig10_12_tsm"), controller, "eso")
    a, b, _ = _pair(scenario, 1.0)
    for key in ("eta", "nu", "tau", "delta_hat"):
        np.testing.assert_array_equal(a.arrays[key], b.arrays[key], err_msg=key)
    np.testing.assert_array_equal(a.total_variation, b.total_variation)


def test_contacts_are_recorded_at_the_same_instants():
    a, b, fast = _pair(load("head_on"), 25.0)
    np.testing.assert_array_equal(a.arrays["eta"], b.arrays["eta"])
    assert fast.contacts.events, "the head-on encounter must touch"
    assert fast.contacts.events == b.simulation.contacts.events
    np.testing.assert_array_equal(a.total_variation, b.total_variation)  # across early block returns


def test_total_variation_is_that_of_every_control_period():
    """The in-loop TV equals sum |tau_k - tau_k-1| over a log taken at the control rate (1 kHz),
    and exceeds that of the 100 Hz log samples (which skip 9 of 10 periods)."""
    scenario = load("paper_fig07_09_backstepping")
    dense = Simulation(scenario.with_simulation(log_rate=1000.0)).run(2.0)
    sparse = Simulation(scenario).run(2.0)
    for a in (dense, sparse):  # the log rate changes nothing simulated
        np.testing.assert_array_equal(a.total_variation, sparse.total_variation)
    np.testing.assert_allclose(dense.total_variation[0], np.abs(np.diff(dense.arrays["tau"], axis=0)).sum(0),
                               rtol=1e-12)
    np.testing.assert_allclose(dense.total_variation[1], np.abs(np.diff(dense.arrays["tau_cmd"], axis=0)).sum(0),
                               rtol=1e-12)
    assert (sparse.total_variation[0] > np.abs(np.diff(sparse.arrays["tau"], axis=0)).sum(0)).all()


def test_ncon_offset_reads_mujocos_contact_count():
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody>" + "".join(
            f"<body pos='{0.15 * i} 0 0'><freejoint/><geom size='.1'/></body>" for i in range(4))
        + "</worldbody></mujoco>")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert data.ncon == 3
    assert ctypes.c_int32.from_address(data._address + _OFFSETS["ncon"]).value == data.ncon

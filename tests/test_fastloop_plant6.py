"""The compiled 6-DOF control loop (usv_mj/fastloop_plant6.py, usv_mj/fastloop_plan6.py): Otter runs,
their records, their logs and their final state are bit for bit the Python loop's (``compiled=False``)."""
import numpy as np
import pytest
from mcap.reader import make_reader

from usv_mj import run as usv_run
from usv_mj.fastloop_plan6 import PlantLoop6
from usv_mj.scenario import load, parse
from usv_mj.sim import Simulation

_OTTER = """
name = "otter_variant"
[simulation]
duration = 4.0
timestep = 0.001
log_rate = {log_rate}
control_rate = 50.0
settle_after = 0.0
[[vessels]]
name = "otter0"
model = "otter"
eta0 = [1.0, -2.0, 0.3]
nu0 = [0.5, 0.0, 0.0]
controller = {{ kind = "heading_autopilot", headings = [[0.0, 40.0], [1.0, -170.0], [2.5, 175.0]], tau_X = -30.0 }}
actuators = {{ kind = "propellers", astern = "{astern}" }}
{disturbance}
"""
_VARYING = ('disturbance = { kind = "current", speed = 0.4, direction_deg = 120.0, time_constant = 2.0, '
            'speed_sigma = 0.1, direction_sigma_deg = 20.0 }')


def _variant(astern="k_neg", log_rate=50.0, disturbance=""):
    return parse(_OTTER.format(astern=astern, log_rate=log_rate, disturbance=disturbance))


def _same_run(fast, slow, a, b):
    assert list(a.arrays) == list(b.arrays)  # the same fields, in the same order
    for key in a.arrays:
        assert np.array_equal(a.arrays[key], b.arrays[key], equal_nan=True), key
    np.testing.assert_array_equal(a.total_variation, b.total_variation)
    assert a.envelope_excursions == b.envelope_excursions
    assert a.status == b.status and str(a.diverged or a.stopped) == str(b.diverged or b.stopped)
    for name in ("qpos", "qvel", "ctrl", "act", "qacc"):  # the trajectory's end, MuJoCo's whole state
        np.testing.assert_array_equal(getattr(fast.data, name), getattr(slow.data, name), err_msg=name)
    assert fast.data.time == slow.data.time
    for name in ("tau", "delta_hat", "_held", "tv"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name), err_msg=name)
    np.testing.assert_array_equal(fast.plant.coupling6.current, slow.plant.coupling6.current)
    for la, lb in zip(getattr(fast.groups[0].controller, "laws", ()), getattr(slow.groups[0].controller, "laws", ())):
        assert (la.z, la.psi_d, la.r_d, la.a_d) == (lb.z, lb.psi_d, lb.r_d, lb.a_d)
    assert fast.rng.bit_generator.state == slow.rng.bit_generator.state


def _pair(scenario, duration=None, **run):
    fast, slow = Simulation(scenario), Simulation(scenario, compiled=False)
    a, b = fast.run(duration, **run), slow.run(duration, **run)
    return fast, slow, a, b


@pytest.mark.parametrize("name, duration", [("otter_step", 21.0), ("otter_heading_autopilot", 3.0),
                                            ("otter_current", 3.0), ("otter_waves", 3.0),
                                            ("otter_ilos_current", 6.0)])
def test_otter_scenarios_run_compiled_bit_for_bit(name, duration):
    fast, slow, a, b = _pair(load(name), duration)
    assert isinstance(fast._compiled_block(), PlantLoop6)
    _same_run(fast, slow, a, b)
    assert fast.plant_records == len(a.arrays["t"]) - 2  # all but the first and the last instant
    assert not hasattr(slow, "plant_records")
    assert a.arrays["eta6"].shape == (len(a.arrays["t"]), 1, 6)
    assert ("psi_d" in a.arrays) == (name != "otter_step")  # the autopilots' internals
    if name == "otter_ilos_current":  # the guidance's internals, written by the block
        assert np.ptp(a.arrays["cross_track"]) > 0.1 and "u_d" in a.arrays
    if name == "otter_waves":  # the sea's wrench reached the hull: it heaves and rolls
        assert np.ptp(a.arrays["eta6"][:, 0, 2]) > 0.05 and np.abs(fast.plant.coupling6.external_force).max() > 0


@pytest.mark.parametrize("astern, log_rate, disturbance", [("k_neg", 50.0, ""), ("k_pos", 10.0, _VARYING),
                                                           ("k_neg", 50.0, _VARYING)])
def test_heading_steps_astern_thrust_and_a_varying_current(astern, log_rate, disturbance):
    """Set-point rows crossing +-180 deg (ssa), negative surge (astern thrust), a Gauss-Markov current
    (the scenario Generator's stream), log instants every 5th period."""
    fast, slow, a, b = _pair(_variant(astern, log_rate, disturbance))
    _same_run(fast, slow, a, b)
    assert fast.plant_periods == 200 and (a.arrays["ctrl"] < 0).any()


def test_a_rerun_after_reset_and_live_calls_repeat_the_python_loop():
    scenario = _variant("k_neg", 50.0, _VARYING)
    fast, slow, a, b = _pair(scenario, 2.0, records_per_call=1)  # a live run: one record per call
    _same_run(fast, slow, a, b)
    fast.reset()
    slow.reset()
    _same_run(fast, slow, fast.run(2.0), slow.run(2.0))


def _messages(path):
    with open(path, "rb") as f:
        return [(c.topic, m.log_time, bytes(m.data)) for _, c, m in make_reader(f).iter_messages(log_time_order=False)]


def test_the_otters_log_is_the_python_loops_message_for_message(tmp_path):
    scenario = load("otter_heading_autopilot").with_simulation(duration=2.0, log_rate=100.0)
    usv_run.record(Simulation(scenario), tmp_path / "fast.mcap", {})
    usv_run.record(Simulation(scenario, compiled=False), tmp_path / "slow.mcap", {})
    fast, slow = _messages(tmp_path / "fast.mcap"), _messages(tmp_path / "slow.mcap")
    assert fast == slow and any("/otter0/state" in t for t, _, _ in fast)


@pytest.mark.parametrize("name", ["mixed_fleet"])
def test_what_the_compiled_6dof_loop_does_not_cover_stays_in_python(name):
    sim = Simulation(load(name))
    assert sim._compiled_block() is None
    sim.run(0.2)
    assert not hasattr(sim, "plant_periods")


def test_a_fleet_of_otters_in_waves_and_current_runs_compiled_bit_for_bit():
    """Three hulls in one group: the sea's rows, the current and the allocation per vessel."""
    text = _OTTER.format(astern="k_pos", log_rate=25.0, disturbance="").replace('\n[[vessels]]', '', 1)
    vessel = text[text.index('name = "otter0"'):]
    scenario = parse(text.split('name = "otter0"')[0] + "[[vessels]]\n" + "\n[[vessels]]\n".join(
        vessel.replace("otter0", f"otter{i}").replace("eta0 = [1.0,", f"eta0 = [{8.0 * i},")
        + 'disturbance = [{ kind = "current", speed = 0.3, direction_deg = 45.0 }, '
          '{ kind = "waves", spectrum = "jonswap", hs = 1.0, tp = 6.0, direction_deg = 30.0, n_frequencies = 20, '
          'n_directions = 1, sampling = "equal_spacing" }]\n' for i in range(3)))
    fast, slow, a, b = _pair(scenario, 2.0)
    assert isinstance(fast._compiled_block(), PlantLoop6) and fast.n == 3
    _same_run(fast, slow, a, b)


_WINDS = [
    'disturbance = { kind = "wind", speed = 7.0, direction_deg = 200.0, gusts = "harris", n_harmonics = 40 }',
    'disturbance = { kind = "wind", speed = 5.0, direction_deg = 80.0, gusts = "gauss_markov", time_constant = 2.0 }',
    'disturbance = [{ kind = "waves", spectrum = "jonswap", hs = 0.6, tp = 4.0, direction_deg = 30.0, n_frequencies = 20, '
    'n_directions = 1, sampling = "equal_spacing" }, { kind = "wind", speed = 9.0, direction_deg = -30.0, '
    'gusts = "norsok", n_harmonics = 30 }, ' + _VARYING.split("= ", 1)[1] + ']',
]


@pytest.mark.parametrize("disturbance", _WINDS, ids=["harris", "gauss_markov", "waves_wind_current"])
def test_the_otter_in_wind_runs_compiled_bit_for_bit(disturbance):
    """The wind's planar load mirrored to FRD (Plant._forces6) in the block, with gusts of each kind
    (the Gauss-Markov one draws from the scenario's stream), alone or with a sea and a varying current."""
    fast, slow, a, b = _pair(_variant("k_neg", 25.0, disturbance), 4.0)
    assert isinstance(fast._compiled_block(), PlantLoop6) and fast.plant_periods > 0
    _same_run(fast, slow, a, b)
    np.testing.assert_array_equal(fast.plant.coupling6.external_force, slow.plant.coupling6.external_force)
    assert np.abs(fast.plant.coupling6.external_force[0, [0, 1, 5]]).min() > 0  # the wind reached the hull

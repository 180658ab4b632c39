"""The compiled block writes the log records itself (usv_mj/fastloop_records.py): runs, their
records, their stops and their MCAP logs are bit for bit the Python loop's (``compiled=False``)."""
import math

import numpy as np
import pytest
from mcap.reader import make_reader

from usv_mj import reproduction as rp
from usv_mj import run as usv_run
from usv_mj.scenario import load, parse
from usv_mj.sim import Simulation

_SCENARIOS = rp._SCENARIOS
_STATE = ("/state", "/pose", "/tf", "/sea/", "/events/")


def _same_run(a, b):
    assert a.arrays.keys() == b.arrays.keys()
    for key in a.arrays:
        assert np.array_equal(a.arrays[key], b.arrays[key], equal_nan=True), key
    np.testing.assert_array_equal(a.total_variation, b.total_variation)
    assert a.envelope_excursions == b.envelope_excursions
    assert a.status == b.status and str(a.diverged or a.stopped) == str(b.diverged or b.stopped)


def _pair(scenario, duration=None):
    fast, slow = Simulation(scenario), Simulation(scenario, compiled=False)
    return fast, slow, fast.run(duration), slow.run(duration)


def _messages(path):
    with open(path, "rb") as f:
        return [(c.topic, m.log_time, bytes(m.data)) for _, c, m in make_reader(f).iter_messages(log_time_order=False)
                if any(p in c.topic for p in _STATE)]


@pytest.mark.parametrize("name", ["paper_fig10_12_tsm", "paper_fig13_15_formation", "paper_fig10_12_tsm_realistic",
                                  "station_keeping_storm", "fleet_v25", "open_loop_turn", "toml_hull"])
def test_runs_with_compiled_records_are_the_python_loops(name):
    fast, slow, a, b = _pair(load(name), 1.5)
    _same_run(a, b)
    assert fast.plant_records == len(a.arrays["t"]) - 2  # all but the first and the last
    assert not hasattr(slow, "plant_records")


def test_the_log_is_the_python_loops_message_for_message(tmp_path):
    """Sea surfaces between the states, the state channel's JSON, poses and /tf: same bytes, same order."""
    scenario = load("paper_fig10_12_tsm_realistic").with_simulation(duration=2.5)
    usv_run.record(Simulation(scenario), tmp_path / "fast.mcap", {})
    usv_run.record(Simulation(scenario, compiled=False), tmp_path / "slow.mcap", {})
    fast, slow = _messages(tmp_path / "fast.mcap"), _messages(tmp_path / "slow.mcap")
    assert fast == slow
    topics = {t for t, _, _ in fast}
    assert "/sea/surface" in topics and "/usv0/state" in topics and len(fast) == 1 + 3 * 126 + 6  # /sea/components, 126 instants at 50 Hz, 2 Hz surfaces


def test_a_guided_fleets_log_is_the_python_loops(tmp_path):
    """ILOS guidance (its internals logged) and thrusters, three hulls: the same messages."""
    scenario = load("cybership2_los_formation").with_simulation(duration=3.0)
    fast = Simulation(scenario)
    usv_run.record(fast, tmp_path / "fast.mcap", {})
    usv_run.record(Simulation(scenario, compiled=False), tmp_path / "slow.mcap", {})
    assert _messages(tmp_path / "fast.mcap") == _messages(tmp_path / "slow.mcap")
    assert fast.plant_records == 31 - 2


def test_a_lower_state_rate_logs_the_same_instants(tmp_path):
    scenario = load("paper_fig13_15_formation").with_simulation(duration=1.3, state_rate=20.0)
    usv_run.record(Simulation(scenario), tmp_path / "fast.mcap", {})
    usv_run.record(Simulation(scenario, compiled=False), tmp_path / "slow.mcap", {})
    assert _messages(tmp_path / "fast.mcap") == _messages(tmp_path / "slow.mcap")


def test_max_speed_stops_at_the_same_record():
    text = rp.far_start_text(max_speed=50.0, duration=1.0)
    fast, slow, a, b = _pair(parse(text))
    assert a.status == "stopped" and a.stopped.time == pytest.approx(0.05)
    _same_run(a, b)


def test_an_exploding_state_diverges_at_the_same_instant():
    text = (_SCENARIOS / "paper_fig10_12_tsm.toml").read_text(encoding="utf-8")
    text = text.replace("timestep = 0.001", "timestep = 0.005").replace("duration = 80.0", "duration = 3.0")
    text = text.replace('controller = { kind = "ftfism" }', 'controller = { kind = "pid", kd = 1.0e4 }')
    fast, slow, a, b = _pair(parse(text))
    assert a.status == "diverged" and a.diverged.time == pytest.approx(0.01)
    _same_run(a, b)
    assert fast.plant_periods >= 1


def test_envelope_excursions_are_found_at_the_same_instants():
    fast, slow, a, b = _pair(parse(rp.far_start_text(duration=1.0)))
    assert {e["quantity"] for e in a.envelope_excursions} == {"speed", "force", "moment"}
    _same_run(a, b)


def test_a_non_finite_record_ends_a_logged_run_where_the_python_loop_does(tmp_path):
    """References that turn NaN at 0.3 s make the commanded tau non-finite: the run's
    FiniteRecords refuses that record in both loops (the run ends diverged, naming field and
    vessel) after the same log; without a recorder both runs go on alike."""
    scenario = load("paper_fig10_12_tsm").with_simulation(duration=0.6)
    results, logs = [], []
    for compiled in (True, False):
        sim = _nan_references_from(Simulation(scenario, compiled=compiled), 0.3)
        path = tmp_path / f"{compiled}.mcap"
        logged = usv_run.record(sim, path, {})
        assert logged.status == "diverged" and "non-finite tau of usv0" in str(logged.diverged)
        logs.append(_messages(path))
        results.append(_nan_references_from(Simulation(scenario, compiled=compiled), 0.3).run())
    assert logs[0] == logs[1] and len(logs[0]) == 3 * 30  # state, pose and /tf of 0.00 .. 0.29 s
    assert not np.isfinite(results[0].arrays["tau_cmd"][-1]).all()
    _same_run(*results)


def _nan_references_from(sim, t_nan):
    """The reference table's rows at and after ``t_nan`` [s] set to NaN (both loops read them)."""
    table = sim.reference_table
    fill = table.fill

    def poisoned(k0, count):
        fill(k0, count)
        table.table[(k0 + np.arange(count)) * table.dt >= t_nan - 1e-9] = np.nan
    table.fill = poisoned
    return sim


def test_a_contact_is_recorded_between_the_same_records():
    """head_on's hulls touch at 18.7 s: the block stops after that period's physics, the event is
    logged there, and the run goes on as the Python loop's."""
    fast, slow, a, b = _pair(load("head_on").with_simulation(duration=20.0))
    assert fast.contacts.events == slow.contacts.events and len(fast.contacts.events) >= 1
    _same_run(a, b)
    assert fast.plant_records == len(a.arrays["t"]) - 2

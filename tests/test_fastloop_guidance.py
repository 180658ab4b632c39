"""The observed references in the compiled plant loop (usv_mj/fastloop_guidance.py) are the Python
loop, bit for bit: the LOS and measured-leader kernels against the objects they twin, then whole
runs (LOS, ILOS, ALOS, the bundled LOS scenarios, measured-leader formations with and without the
model-based feed-forward, with sensors), each compiled against ``compiled=False``."""
import re

import numpy as np
import pytest

from usv_mj import fastloop_guidance as fg
from usv_mj.formation.slots import FormationReference, MeasuredLeader
from usv_mj.los import LOSGuidance, polyline, spline_path
from usv_mj.scenario import load, parse, resolve
from usv_mj.sim import Simulation

_WALK = 3000  # observations along the path
_SENSORS = 'sensors = { gnss_sigma = 0.01, compass_sigma_deg = 0.5, gyro_sigma = 0.002, latency = 0.02 }'


# --- kernels against the objects -----------------------------------------------------------------
@pytest.mark.parametrize("method, gain", [("los", 0.0), ("ilos", 0.05), ("alos", 0.005)])
def test_los_kernel_is_the_guidance_object(method, gain):
    path = spline_path([[0.0, 0.0], [20.0, 5.0], [30.0, 30.0], [10.0, 40.0]]).offset(1.5)
    ref = LOSGuidance(path, lookahead=2.0, speed=0.4, method=method, gain=gain, acceptance=1.0)
    par = np.array([2.0, 0.4, gain, 1.0, 2.0])
    seg, st = np.zeros(1, np.int64), np.array([0.0, np.nan, 0.0, 0.0, 0.0])
    internals, out = np.zeros(3), np.zeros((3, 3))
    rng = np.random.default_rng(2)
    switched = 0
    for k in range(_WALK):
        t = 0.02 * k
        s = k / _WALK * len(path.points)
        p = path.points[min(int(s), len(path.points) - 1)] + rng.normal(size=2) * 3.0
        ref.observe(t, np.array([[p[0], p[1], 0.3]]), np.zeros((1, 3)))
        fg.los_step(t, p[0], p[1], fg._METHODS[method], par, path.points, path.angle, path.length, path.start,
                    len(path.length), seg, st, internals, out)
        assert seg[0] == ref.segment and st[0] == ref.state and st[2] == ref.psi_d
        np.testing.assert_array_equal(out, ref.sample(t))
        np.testing.assert_array_equal(internals, [ref.internals[key][0] for key in fg._INTERNALS])
        switched = max(switched, ref.segment)
    assert switched > 100  # the walk visits most of the path's segments
    assert method == "los" or ref.state != 0.0


@pytest.mark.parametrize("frame", ["world", "leader"])
@pytest.mark.parametrize("model", [True, False])
def test_leader_kernels_are_the_measured_leader_and_its_formation(frame, model):
    mass = np.array([[25.8, 0.0, 0.0], [0.0, 33.8, 1.0115], [0.0, 1.0115, 2.76]])
    leader = MeasuredLeader(0, [1.0, 2.0, 0.3], [0.5, 0.0, 0.1], mass=mass if model else None)
    formation = FormationReference(leader, [[-3.0, 1.0], [-3.0, -1.0], [-6.0, 0.0]], frame)
    st = np.array([leader.eta, leader.eta_dot, leader.eta_ddot])
    sc, rot, tmp, raw, out = np.array([leader.t, 0.0]), np.zeros((3, 3)), np.zeros(3), np.zeros(3), np.zeros((3, 3, 3))
    mass_inv = np.zeros((3, 3)) if leader.mass_inv is None else leader.mass_inv
    rng = np.random.default_rng(7)
    t = 0.0
    for _ in range(400):
        t = t + 0.001 * rng.integers(1, 30)  # uneven periods: dt enters the filter
        eta, nu, tau, dhat = (rng.normal(size=(2, 3)) for _ in range(4))
        ex = np.exp(-(t - leader.t) / leader.filter_time)
        leader.observe(t, eta, nu, tau, dhat)
        fg.leader_observe(t, eta[0], nu[0], tau[0], dhat[0], model, mass_inv, ex, st, sc, rot, tmp, raw)
        np.testing.assert_array_equal(st, [leader.eta, leader.eta_dot, leader.eta_ddot])
        fg.formation_rows(t, st, sc, 0 if frame == "world" else 1, formation.offsets, out)
        np.testing.assert_array_equal(out, formation.sample(t))
    assert np.all(leader.eta_ddot != 0.0)


# --- whole runs ----------------------------------------------------------------------------------
def _assert_same(scenario, duration, mutate=None):
    fast, slow = Simulation(scenario), Simulation(scenario, compiled=False)
    for sim in (fast, slow):
        if mutate is not None:
            mutate(sim)
    a, b = fast.run(duration), slow.run(duration)
    control = int(round(duration / fast.control_dt))
    assert fast.plant_periods == control, (getattr(fast, "plant_periods", None), control)  # every period compiled
    assert fast.plant_records == len(a.arrays["t"]) - 2  # the block wrote every record but the first and last
    assert not hasattr(slow, "plant_periods")
    assert a.arrays.keys() == b.arrays.keys()
    for key in a.arrays:
        assert np.array_equal(a.arrays[key], b.arrays[key], equal_nan=True), key
    np.testing.assert_array_equal(a.total_variation, b.total_variation)
    return fast, a


_LOS_CURRENT = open(resolve("cybership2_los_current")).read()


@pytest.mark.parametrize("kind, extra", [("los", ""), ("ilos", ", gain = 0.05"), ("alos", ", gain = 0.005")])
def test_los_kinds_are_bit_identical(kind, extra):
    line = (f'reference = {{ kind = "{kind}", waypoints = [[0.0, 0.0], [6.0, 0.0], [9.0, 3.0]], lookahead = 2.0, '
            f'speed = 0.3, acceptance = 1.0{extra} }}')
    text = re.sub(r"^reference = .*$", line, _LOS_CURRENT, flags=re.M)
    _, a = _assert_same(parse(text), 3.0)
    assert kind == "los" or np.any(a.arrays["los_state"] != 0.0)


@pytest.mark.parametrize("name", ["cybership2_los_current", "cybership2_los_formation"])
def test_bundled_los_scenarios_are_bit_identical(name):
    _, a = _assert_same(load(name), 3.0)
    assert {"cross_track", "along_track", "los_state"} <= a.arrays.keys()


def _measured(frame="world", reference=None):
    text = open(resolve("paper_fig13_15_formation")).read()
    text = text.replace('source = "reference"', 'source = "measured"').replace('frame = "world"', f'frame = "{frame}"')
    if reference is not None:
        text = re.sub(r"^reference = .*$", f"reference = {reference}", text, flags=re.M)
    return parse(text)


def _no_model(sim):
    sim.formation.reference.leader.mass_inv = None  # eta'' from the backward difference of eta'


@pytest.mark.parametrize("frame, model", [("world", True), ("leader", True), ("leader", False)])
def test_measured_leader_formations_are_bit_identical(frame, model):
    _assert_same(_measured(frame), 1.0, None if model else _no_model)


@pytest.mark.parametrize("reference", [
    '{ kind = "waypoints", times = [0.0, 1.0, 2.5], points = [[0.0, 0.0], [2.0, 1.0], [3.0, 4.0]] }',
    '{ kind = "lemniscate", size = 10.0, period = 7.0 }'])
def test_measured_leader_on_spline_references_is_bit_identical(reference):
    """The leader's own reference is sampled in a block at the clock instants the Python loop
    samples it one at a time."""
    _assert_same(_measured("leader", reference), 1.0)


def test_measured_formation_behind_an_los_leader_with_sensors_is_bit_identical():
    """The sensors' noise (drawn from the scenario stream) reaches the leader's measured state."""
    text = open(resolve("cybership2_los_formation")).read()
    text = text.replace('controller = { kind = "autopilot" }', 'controller = { kind = "autopilot" }\n' + _SENSORS)
    text = re.sub(r'^reference = \{ kind = "ilos".*offset = .*$', "", text, flags=re.M)  # followers: no own path
    text = text.replace("[[vessels]]", '[formation]\nleader = "lead"\nshape = "line_abreast"\nspacing = 2.0\n'
                                       'frame = "leader"\nsource = "measured"\n\n[[vessels]]', 1)
    fast, _ = _assert_same(parse(text), 2.0)
    assert len(fast._observed_refs) == 2  # the leader's ILOS and the formation's measured slot


def test_a_formation_following_an_los_leaders_reference_stays_in_python():
    """Its slots sample the leader's guidance (which observes the fleet): not precomputable ahead."""
    text = open(resolve("cybership2_los_formation")).read()
    text = re.sub(r'^reference = \{ kind = "ilos".*offset = .*$', "", text, flags=re.M)
    text = text.replace("[[vessels]]", '[formation]\nleader = "lead"\nshape = "line_abreast"\nspacing = 2.0\n\n'
                                       '[[vessels]]', 1)
    sim = Simulation(parse(text))
    sim.run(0.2)
    assert not hasattr(sim, "plant_periods")


def test_reset_repeats_a_compiled_run_bit_for_bit():
    sim = Simulation(_measured("leader"))
    first = sim.run(0.5).arrays
    sim.reset()
    again = sim.run(0.5).arrays
    assert sim.plant_periods == 2 * 500
    for key in first:
        assert np.array_equal(first[key], again[key], equal_nan=True), key
    los = Simulation(load("cybership2_los_current"))
    first = los.run(2.0).arrays
    los.reset()
    again = los.run(2.0).arrays
    for key in first:
        assert np.array_equal(first[key], again[key], equal_nan=True), key


@pytest.mark.parametrize("frame", ["world", "leader"])
def test_every_reference_kind_samples_the_same_bits_in_a_block(frame):
    """A block samples the fixed references (any kind) at its clock instants all at once; the Python
    loop samples them one instant at a time (ReferenceTable.direct): the same bits, bare and as a
    formation's slots."""
    from tests.test_reference_specs import TABLES
    from tests.kinds import make_reference
    steps = np.full(40 * 20 + 1, 0.001)
    steps[0] = 3.0
    times = np.add.accumulate(steps)[::20]  # d.time's sums, off the k dt grid
    for table in TABLES:
        slots = FormationReference(make_reference(table), [[-3.0, 1.0], [2.0, -2.0]], frame)
        for ref in (make_reference(table), slots):
            block = np.asarray(ref.sample(times))
            one_by_one = np.stack([np.asarray(ref.sample(float(t))) for t in times])
            assert np.array_equal(block, one_by_one), (table, type(ref).__name__)


def test_refilling_the_window_of_predicted_instants_is_bit_identical(monkeypatch):
    """A window of 7 periods: the blocks (10 periods a log instant here) refill it from the clock."""
    monkeypatch.setattr(fg, "_WINDOW", 7)
    _assert_same(_measured("leader", '{ kind = "lemniscate", size = 10.0, period = 7.0 }'), 0.3)
    _assert_same(load("cybership2_los_formation"), 1.0)

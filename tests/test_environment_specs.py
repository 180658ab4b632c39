"""Disturbance and sensor kinds: registered typed specs, the builders' convention, bit-exact
equality with the constructors the old dict factories called, one shared model per distinct
spec, each vessel's own hull, and bad tables refused with the whole key path."""
import dataclasses
import math
import re
import tomllib

import numpy as np
import pytest

from usv_mj import environment
from usv_mj.environment import HullGeometry, analytic, build_environment, parse_disturbances
from usv_mj.environment.analytic import HarmonicDisturbance
from usv_mj.environment.current import Current, CurrentParams
from usv_mj.environment.waves import BoxHull, Waves, WaveSpectrum
from usv_mj.environment.wind import Wind, WindLoadParams
from usv_mj.registry import DISTURBANCES, SENSORS
from usv_mj.scenario import SCENARIOS_DIR
from usv_mj.sensors import DEFAULT_KIND, NavigationSensorsSpec, SensorParams, Sensors
from usv_mj.specs import SpecError, parse, to_table
from kinds import CS2

_CS2 = HullGeometry(wind=CS2.wind, waves=CS2.waves)
# Kinds with fields that have no default, and the least each needs (a sea needs its H_s and T_p).
_REQUIRED = {"constant": {"vec": [0.1, -0.05, 0.01]},
             "sinusoids": {"amplitude": [0.1, 0.1, 0.01], "omega": 0.5},
             "waves": {"hs": 0.05, "tp": 1.2}}
_EFFECTS = {"none": "analytic", "paper_leader": "analytic", "paper_follower": "analytic", "constant": "analytic",
            "sinusoids": "analytic", "current": "current", "wind": "force", "waves": "force"}


def _states(n, seed=0, count=4):
    """A few (t, eta, nu) of n vessels: positions over a few metres, every heading, moving."""
    rng = np.random.default_rng(seed)
    return [(0.37 * k, rng.normal(0.0, 3.0, (n, 3)), rng.normal(0.0, 0.3, (n, 3))) for k in range(count)]


def _required(cls):
    return {f.name for f in dataclasses.fields(cls)
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING}


# -- registration -----------------------------------------------------------------------------------
def test_the_kinds_and_their_effects():
    assert {k: DISTURBANCES.get(k).spec.effect for k in DISTURBANCES.names()} == _EFFECTS
    assert SENSORS.names() == [DEFAULT_KIND] == ["navigation"]


@pytest.mark.parametrize("family, kind", [(DISTURBANCES, k) for k in _EFFECTS] + [(SENSORS, "navigation")])
def test_every_field_has_a_doc_and_the_required_ones_are_known(family, kind):
    cls = family.get(kind).spec
    for f in dataclasses.fields(cls):
        assert f.metadata["spec"]["doc"], f"{kind}.{f.name} has no doc"
    assert _required(cls) == set(_REQUIRED.get(kind, {}))


@pytest.mark.parametrize("kind", sorted(_EFFECTS))
def test_every_default_spec_builds_what_its_effect_says(kind):
    spec = DISTURBANCES.parse({"kind": kind, **_REQUIRED.get(kind, {})}, "d")
    model = DISTURBANCES.build(spec, n=2, rng=np.random.default_rng(0), hulls=[_CS2, _CS2])
    t, eta, nu = _states(2)[1]
    if spec.effect == "analytic":
        assert (model is None) == (kind == "none")
        if model is not None:
            assert isinstance(model, HarmonicDisturbance) and np.all(np.isfinite(model.acceleration(t)))
    elif spec.effect == "current":
        model.step(0.1)
        assert model.velocity(t, eta[:, :2]).shape == (2, 2)
    else:
        model.step(0.1)
        tau = model.force(t, eta, nu)
        assert tau.shape == (2, 3) and np.all(np.isfinite(tau)) and np.any(tau != 0)


def test_default_sensors_are_perfect():
    spec = SENSORS.parse({}, "sensors", default_kind="navigation")
    assert spec == NavigationSensorsSpec()
    sensors = SENSORS.build(spec, n=2, rng=np.random.default_rng(0))
    t, eta, nu = _states(2)[0]
    got = sensors.measure(t, eta, nu)
    np.testing.assert_array_equal(got[0], eta)
    np.testing.assert_array_equal(got[1], nu)


def test_every_bundled_scenario_parses_and_round_trips():
    count = 0
    for path in sorted(SCENARIOS_DIR.glob("*.toml")):
        for i, vessel in enumerate(tomllib.loads(path.read_text()).get("vessels", [])):
            where = f"{path.name}: vessels[{i}]"
            for spec in parse_disturbances(vessel.get("disturbance", {"kind": "none"}), f"{where}.disturbance"):
                assert DISTURBANCES.parse(to_table(spec), "again") == spec
                count += 1
            if "sensors" in vessel:
                spec = SENSORS.parse(vessel["sensors"], f"{where}.sensors", default_kind="navigation")
                assert parse(NavigationSensorsSpec, to_table(spec), "again", ignore=("kind",)) == spec
    assert count > 100   # the fleets' 125 + the paper's and the storms'


# -- the builders against the constructors the old dict factories called --------------------------
def _same_forces(a, b, n):
    for t, eta, nu in _states(n, seed=3):
        a.step(0.05), b.step(0.05)
        np.testing.assert_array_equal(a.force(t, eta, nu), b.force(t, eta, nu))


def _build(table, n, seed):
    return DISTURBANCES.build(DISTURBANCES.parse(table, "d"), n=n, rng=np.random.default_rng(seed), hulls=[_CS2] * n)


@pytest.mark.parametrize("table, old", [
    ({"kind": "paper_leader"}, analytic.paper_leader),
    ({"kind": "paper_follower"}, analytic.paper_follower),
    ({"kind": "constant", "vec": [0.1, -2, 0.01]}, lambda: analytic.constant([0.1, -2, 0.01])),
    ({"kind": "sinusoids", "amplitude": [[4.0, -1.0], [6, 0], [0, 0]], "omega": [0.3, 0.6, 0.0],
      "phase": [[-0.7, 0.1], [0.5, 0.0], [0.0, 0.0]], "ramp": [0, 0.2, 0.05]},
     lambda: analytic.sinusoids([[4.0, -1.0], [6, 0], [0, 0]], [0.3, 0.6, 0.0],
                                [[-0.7, 0.1], [0.5, 0.0], [0.0, 0.0]], ramp=[0, 0.2, 0.05])),
    ({"kind": "sinusoids", "amplitude": [0.02, 0.01, 0.005], "omega": 0.5}, lambda: analytic.sinusoids([0.02, 0.01, 0.005], 0.5)),
])
def test_analytic_kinds_equal_the_old_factories(table, old):
    t = np.linspace(0.0, 40.0, 17)
    np.testing.assert_array_equal(_build(table, 1, 0).acceleration(t), old().acceleration(t))


def test_current_equals_the_old_factory():
    table = {"kind": "current", "speed": 0.1, "direction_deg": 30, "time_constant": 30.0, "speed_sigma": 0.01,
             "direction_sigma_deg": 5.0, "speed_max": 0.2, "gradient": [[0.0, 0.01], [0.01, 0.0]], "origin": [1, 2]}
    old = Current(CurrentParams(speed=0.1, direction=math.radians(30), time_constant=30.0, speed_sigma=0.01,
                                direction_sigma=math.radians(5.0), speed_limits=(0.0, 0.2),
                                gradient=np.array([[0.0, 0.01], [0.01, 0.0]]), origin=np.array([1.0, 2.0])),
                  np.random.default_rng(4))
    new = _build(table, 3, 4)
    for t, eta, _ in _states(3):
        new.step(0.1), old.step(0.1)
        np.testing.assert_array_equal(new.velocity(t, eta[:, :2]), old.velocity(t, eta[:, :2]))


@pytest.mark.parametrize("table, kwargs", [
    ({"kind": "wind", "speed": 3, "direction_deg": -30}, dict(speed=3.0, direction=math.radians(-30))),
    ({"kind": "wind", "speed": 2.0, "direction_deg": 200, "gusts": "harris"},
     dict(speed=2.0, direction=math.radians(200), gusts="harris")),
    ({"kind": "wind", "speed": 3, "gusts": "norsok", "n_harmonics": 40, "height": 5, "f_max": 1},
     dict(speed=3.0, direction=0.0, gusts="norsok", n_harmonics=40, height=5.0, frequency_band=(1e-3, 1.0))),
    ({"kind": "wind", "speed": 1.5, "gusts": "gauss_markov", "gust_sigma": 0.3, "time_constant": 4},
     dict(speed=1.5, direction=0.0, gusts="gauss_markov", gust_sigma=0.3, time_constant=4.0)),
])
def test_wind_equals_the_old_factory(table, kwargs):
    old = Wind(hull=CS2.wind, rng=np.random.default_rng(5), **kwargs)
    _same_forces(_build(table, 3, 5), old, 3)


def test_wind_hull_overrides_are_kept():
    wind = _build({"kind": "wind", "speed": 4.0, "A_F": 0.05, "c_x": 0.6}, 2, 0)
    assert wind.hull == dataclasses.replace(CS2.wind, A_F=0.05, c_x=0.6, source="scenario")
    assert _build({"kind": "wind", "speed": 4.0, "c_n": 0.2}, 1, 0).hull.source == CS2.wind.source


@pytest.mark.parametrize("table, kwargs", [
    ({"kind": "waves", "spectrum": "jonswap", "hs": 0.015, "tp": 0.8, "direction_deg": 120},
     dict(spectrum=WaveSpectrum(kind="jonswap", hs=0.015, tp=0.8), direction=math.radians(120))),
    ({"kind": "waves", "spectrum": "pm", "hs": 0.03, "tp": 1.1, "spreading": "cos2", "n_frequencies": 20,
      "n_directions": 3}, dict(spectrum=WaveSpectrum(kind="pm", hs=0.03, tp=1.1), spreading="cos2",
                               n_frequencies=20, n_directions=3)),
    ({"kind": "waves", "hs": 0.02, "tp": 0.9, "gamma": 2, "spreading": "none", "first_order": False},
     dict(spectrum=WaveSpectrum(hs=0.02, tp=0.9, gamma=2.0), spreading="none", first_order=False)),
])
def test_waves_equal_the_old_factory(table, kwargs):
    old = Waves(hull=CS2.waves, rng=np.random.default_rng(6), **kwargs)
    _same_forces(_build(table, 2, 6), old, 2)


def test_sensors_equal_the_old_factory():
    table = {"gnss_sigma": 0.01, "compass_sigma_deg": 0.5, "compass_bias_rw_deg": 0.1, "gyro_sigma": 0.002,
             "gyro_bias_rw": 1e-3, "velocity_sigma": 0.01, "latency": 0.02, "buffer": 64}
    new = SENSORS.build(SENSORS.parse(table, "sensors", default_kind="navigation"), n=2, rng=np.random.default_rng(7))
    old = Sensors(SensorParams(gnss_sigma=0.01, compass_sigma=0.5 * (math.pi / 180),
                               compass_bias_rw=0.1 * (math.pi / 180), gyro_sigma=0.002, gyro_bias_rw=1e-3,
                               velocity_sigma=0.01, latency=0.02, buffer=64), 2, np.random.default_rng(7))
    for i, (_, eta, nu) in enumerate(_states(2, count=30)):
        for a, b in zip(new.measure(0.01 * i, eta, nu), old.measure(0.01 * i, eta, nu)):
            np.testing.assert_array_equal(a, b)


# -- the environment: sums, sharing, draw order, hulls ---------------------------------------------
def _specs(*tables):
    return tuple(DISTURBANCES.parse(t, "d") for t in tables)


_WIND = {"kind": "wind", "speed": 2.0, "direction_deg": 200, "gusts": "harris"}
_WAVES = {"kind": "waves", "hs": 0.015, "tp": 0.8, "direction_deg": 120}
_CURRENT = {"kind": "current", "speed": 0.03, "direction_deg": 45, "time_constant": 10.0, "speed_sigma": 0.01}


def test_equal_field_specs_share_one_model_built_in_order_of_first_occurrence():
    specs = [_specs(_WIND, {"kind": "paper_leader"}), _specs({"kind": "none"}, _WAVES, {**_WIND, "speed": 2}),
             _specs(_CURRENT, _WAVES)]
    env = build_environment(specs, [_CS2] * 3, np.random.default_rng(8))
    assert [m.tolist() for _, m in env.forces] == [[0, 1], [1, 2]] and [m.tolist() for _, m in env.currents] == [[2]]
    # The same draws as building the three models one after the other from one generator.
    rng = np.random.default_rng(8)
    wind = Wind(hull=CS2.wind, speed=2.0, direction=math.radians(200), gusts="harris", rng=rng)
    waves = Waves(hull=CS2.waves, spectrum=WaveSpectrum(hs=0.015, tp=0.8), direction=math.radians(120),
                  rng=rng)
    current = Current(CurrentParams(speed=0.03, direction=math.radians(45), time_constant=10.0, speed_sigma=0.01), rng)
    _same_forces(env.forces[0][0], wind, 2)
    _same_forces(env.forces[1][0], waves, 2)
    current.step(0.3), env.currents[0][0].step(0.3)
    np.testing.assert_array_equal(env.currents[0][0].velocity(0.0, np.zeros((1, 2))), current.velocity(0.0, np.zeros((1, 2))))
    assert env.harmonic[1] is None and env.harmonic[2] is None
    t = np.linspace(0.0, 9.0, 5)
    np.testing.assert_array_equal(env.harmonic[0].acceleration(t), analytic.paper_leader().acceleration(t))


def test_a_vessels_analytic_disturbances_are_summed():
    parts = [{"kind": "paper_leader"}, {"kind": "constant", "vec": [0.1, 0.0, -0.02]},
             {"kind": "sinusoids", "amplitude": [0.3, 0.2, 0.1], "omega": [1.0, 2.0, 3.0]}]
    env = build_environment([_specs(*parts)], [_CS2], np.random.default_rng(0))
    t = np.linspace(0.0, 20.0, 11)
    total = sum(_build(p, 1, 0).acceleration(t) for p in parts)
    np.testing.assert_allclose(env.harmonic[0].acceleration(t), total, rtol=1e-13, atol=1e-13)


_OTHER = HullGeometry(wind=WindLoadParams(A_F=0.3, A_L=1.1, L_oa=2.0), waves=BoxHull(L=2.0, B=1.08, T=0.25))


@pytest.mark.parametrize("table", [_WIND, _WAVES])
def test_one_field_loads_each_vessel_on_its_own_hull(table):
    mixed = _build_with(table, [_CS2, _OTHER, _CS2])
    alone = [_build_with(table, [h] * 3) for h in (_CS2, _OTHER)]
    for t, eta, nu in _states(3, seed=5):
        tau = mixed.force(t, eta, nu)
        np.testing.assert_allclose(tau[[0, 2]], alone[0].force(t, eta, nu)[[0, 2]], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(tau[1], alone[1].force(t, eta, nu)[1], rtol=1e-12, atol=1e-15)
    assert not np.allclose(alone[0].force(*_states(3)[1]), alone[1].force(*_states(3)[1]))


def _build_with(table, hulls):
    return DISTURBANCES.build(DISTURBANCES.parse(table, "d"), n=len(hulls), rng=np.random.default_rng(2), hulls=hulls)


def test_one_sea_refuses_hulls_in_different_water():
    salt = HullGeometry(wind=_CS2.wind, waves=dataclasses.replace(_CS2.waves, rho=1025.0))
    with pytest.raises(ValueError, match="must share rho and g"):
        _build_with(_WAVES, [_CS2, salt])


# -- bad tables: SpecError with the whole key path ---------------------------------------------------
_D = "vessels[0].disturbance[1]"
_KINDS = "constant, current, none, paper_follower, paper_leader, sinusoids, waves, wind"
_BAD_DISTURBANCES = [
    ({"kind": "waves", "hs": -1.0, "tp": 1.0}, f"{_D}.hs = -1.0: expected a number > 0"),
    ({"kind": "waves", "hs": "0.05", "tp": 1.0}, f"{_D}.hs = '0.05': expected a number > 0"),
    ({"kind": "waves", "hs": True, "tp": 1.0}, f"{_D}.hs = True: expected a number > 0"),
    ({"kind": "waves", "hs": math.nan, "tp": 1.0}, f"{_D}.hs = nan: expected a number > 0"),
    ({"kind": "waves", "hs": 0.05, "tp": 0.0}, f"{_D}.tp = 0.0: expected a number > 0"),
    ({"kind": "waves", "hs": 0.05}, f"{_D}.tp: missing; expected a number > 0"),
    ({"kind": "waves", "hs": 0.05, "tp": 1.0, "gamma": 0.5}, f"{_D}.gamma = 0.5: expected a number >= 1 and <= 7"),
    ({"kind": "waves", "hs": 0.05, "tp": 1.0, "n_frequencies": 100000},
     f"{_D}.n_frequencies = 100000: expected an integer >= 1 and <= 1000"),
    ({"kind": "waves", "hs": 0.05, "tp": 1.0, "n_frequencies": 12.5},
     f"{_D}.n_frequencies = 12.5: expected an integer >= 1 and <= 1000"),
    ({"kind": "waves", "hs": 0.05, "tp": 1.0, "n_frequencies": 1000, "n_directions": 21},
     f"{_D}.n_directions = 21: expected n_frequencies x n_directions <= 20000 components"),
    ({"kind": "waves", "hs": 0.05, "tp": 1.0, "spreading": "cos4"},
     f"{_D}.spreading = 'cos4': expected one of 'none', 'cos2', 'cos2s'"),
    ({"kind": "waves", "hs": 0.05, "tp": 1.0, "drift": 1}, f"{_D}.drift = 1: expected true or false"),
    ({"kind": "waves", "Hs": 0.05, "tp": 1.0}, f"{_D}.Hs: unknown key; expected one of hs, tp, spectrum, gamma,"),
    ({"kind": "tsunami"}, f"{_D}.kind = 'tsunami': unknown disturbance kind; expected one of {_KINDS}"),
    ({"speed": 1.0}, f"{_D}.kind: missing; expected one of {_KINDS}"),
    ({"kind": "current", "speed": -0.1}, f"{_D}.speed = -0.1: expected a number >= 0"),
    ({"kind": "current", "speed": {"value": 0.1}}, f"{_D}.speed = {{'value': 0.1}}: expected a number >= 0"),
    ({"kind": "current", "time_constant": -5.0}, f"{_D}.time_constant = -5.0: expected a number > 0"),
    ({"kind": "current", "speed": 0.1, "speed_min": 0.2}, f"{_D}.speed_min = 0.2: expected a number <= speed = 0.1"),
    ({"kind": "current", "origin": [1.0, 2.0, 3.0]}, f"{_D}.origin = [1.0, 2.0, 3.0]: expected a list of 2 finite numbers"),
    ({"kind": "current", "gradient": [[0.0, 0.1], [0.1]]}, f"{_D}.gradient[1] = [0.1]: expected a list of 2 finite numbers"),
    ({"kind": "wind", "speed": 5.0, "gusts": "davenport"},
     f"{_D}.gusts = 'davenport': expected one of 'none', 'harris', 'norsok', 'gauss_markov'"),
    ({"kind": "wind", "gusts": "harris"}, f"{_D}.speed = 0.0: expected a number > 0 with gusts = 'harris'"),
    ({"kind": "wind", "f_min": 0.5, "f_max": 0.1}, f"{_D}.f_max = 0.1: expected a number > f_min = 0.5"),
    ({"kind": "wind", "n_harmonics": 0}, f"{_D}.n_harmonics = 0: expected an integer >= 1 and <= 10000"),
    ({"kind": "wind", "A_F": -0.1}, f"{_D}.A_F = -0.1: expected a number >= 0"),
    ({"kind": "constant", "vec": [0.1, 0.2]}, f"{_D}.vec = [0.1, 0.2]: expected a list of 3 finite numbers"),
    ({"kind": "constant", "vec": [0.1, math.inf, 0.0]}, f"{_D}.vec[1] = inf: expected a finite number"),
    ({"kind": "sinusoids", "amplitude": [[1.0, 2.0], [1.0], [1.0, 2.0]], "omega": 1.0},
     f"{_D}.amplitude = ((1.0, 2.0), (1.0,), (1.0, 2.0)): expected 3 rows of one length K <= 1000"),
    ({"kind": "sinusoids", "amplitude": [[1.0, 2.0]] * 3, "omega": [[1.0, 2.0, 3.0]] * 3},
     f"{_D}.omega = ((1.0, 2.0, 3.0), (1.0, 2.0, 3.0), (1.0, 2.0, 3.0)): expected a number, 3 numbers or 3 rows of 1 or 2"),
    ({"kind": "paper_leader", "scale": 2.0}, f"{_D}.scale: unknown key"),
    (0.5, f"{_D} = 0.5: expected a table with a 'kind'"),
]


@pytest.mark.parametrize("table, message", _BAD_DISTURBANCES)
def test_bad_disturbances_are_refused_with_the_key_path(table, message):
    with pytest.raises(SpecError, match="^" + re.escape(message)):
        parse_disturbances([{"kind": "none"}, table], "vessels[0].disturbance")


_S = "vessels[2].sensors"
_BAD_SENSORS = [
    ({"buffer": 1e12}, f"{_S}.buffer = 1000000000000.0: expected an integer >= 2 and <= 100000"),
    ({"buffer": 10 ** 12}, f"{_S}.buffer = 1000000000000: expected an integer >= 2 and <= 100000"),
    ({"buffer": 1}, f"{_S}.buffer = 1: expected an integer >= 2 and <= 100000"),
    ({"gnss_sigma": -0.01}, f"{_S}.gnss_sigma = -0.01: expected a number >= 0"),
    ({"latency": "20ms"}, f"{_S}.latency = '20ms': expected a number >= 0"),
    ({"latency": math.inf}, f"{_S}.latency = inf: expected a number >= 0"),
    ({"wrap_heading": "yes"}, f"{_S}.wrap_heading = 'yes': expected true or false"),
    ({"compass_sigma": 0.5}, f"{_S}.compass_sigma: unknown key; expected one of gnss_sigma, gnss_bias_rw, "
                             "compass_sigma_deg"),
    ({"kind": "lidar"}, f"{_S}.kind = 'lidar': unknown sensor kind; expected one of navigation"),
]


@pytest.mark.parametrize("table, message", _BAD_SENSORS)
def test_bad_sensors_are_refused_with_the_key_path(table, message):
    with pytest.raises(SpecError, match="^" + re.escape(message)):
        SENSORS.parse(table, _S, default_kind="navigation")


def test_specs_built_in_python_are_checked_too():
    with pytest.raises(SpecError, match=re.escape("hs = -0.1: expected a number > 0")):
        DISTURBANCES.get("waves").spec(hs=-0.1, tp=1.0)
    with pytest.raises(SpecError, match=re.escape("A_F = -1.0: expected a number >= 0")):
        WindLoadParams(A_F=-1.0, A_L=0.1, L_oa=1.0)
    with pytest.raises(SpecError, match=re.escape("T = 0.0: expected a number > 0")):
        BoxHull(L=1.0, B=0.3, T=0.0)

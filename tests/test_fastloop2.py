"""The compiled plant loop (usv_mj/fastloop_plant.py) is the Python loop, bit for bit: each numba
twin against its numpy code, then whole scenarios with thrusters, sensors, current, wind and waves."""
import math
import re

import numpy as np
import pytest

from usv_mj import fastloop_kernels as fk
from usv_mj.actuation import ThrusterActuation
from usv_mj.environment.current import Current, CurrentParams
from usv_mj.scenario import load, parse, resolve
from usv_mj.sensors import SensorParams, Sensors
from usv_mj.sim import Simulation

ROOT = resolve("head_on").parents[1]


def _layout():
    from usv_mj.vessels import get
    return get("cybership2").layout(None)


# --- kernels against their numpy twins -----------------------------------------------------------
def test_allocation_and_propeller_kernels_are_their_numpy_twins():
    act = ThrusterActuation(_layout(), 1)
    al, lay, dyn = act.allocator, act.layout, act.dynamics
    rng = np.random.default_rng(5)
    k, dt = lay.k, 0.01
    decay, rate_dt = np.exp(-dt / lay.time_constant), lay.rate_limit * dt
    shaft = np.zeros(k)
    wt, cand, f, thrust = np.zeros(3), np.zeros(3 ** k * k), np.zeros(k), np.zeros(k)
    saturated = 0
    for trial in range(3000):
        tau = rng.normal(size=3) * np.array([3.0, 0.3, 0.8]) * (1 + 4 * (trial % 3 == 0))
        ref = al.allocate(tau[None])[0]
        fk.allocate(tau, al.weights, al._gain[0], al._offset, al._gain_flat, al._A, lay.f_min, lay.f_max, al._tol,
                    wt, cand, f)
        saturated += not np.allclose(ref @ al.B.T, tau)
        np.testing.assert_array_equal(f, ref)
        want = dyn.step(ref[None], dt)[0]
        fk.propeller_step(f, shaft, lay.f_min, lay.f_max, lay.k_forward, lay.k_reverse, lay.n_max, decay, rate_dt,
                          thrust)
        np.testing.assert_array_equal(shaft, dyn.shaft_speed[0])
        np.testing.assert_array_equal(thrust, want)
    assert saturated > 500  # both the feasible fast path and the enumeration are exercised


def test_sensor_kernel_is_its_numpy_twin():
    params = SensorParams(gnss_sigma=0.01, gnss_bias_rw=0.003, compass_sigma=0.01, compass_bias_rw=0.001,
                          velocity_sigma=0.02, gyro_sigma=0.002, gyro_bias_rw=0.001, latency=0.035, buffer=8)
    sensor = Sensors(params, 1, np.random.default_rng(3))
    draws = np.random.default_rng(3)
    times, samples, clock, bias, out = np.full(8, -np.inf), np.zeros((8, 6)), np.array([-1.0, np.nan]), np.zeros(4), np.zeros(6)
    rng = np.random.default_rng(1)
    for j in range(60):
        t = 0.01 * j
        eta, nu = rng.normal(size=(1, 3)), rng.normal(size=(1, 3))
        e, v = sensor.measure(t, eta, nu)
        fk.sensor_measure(t, eta[0], nu[0], draws.standard_normal(10), times, samples, clock, bias, params.white,
                          params.walk, params.latency, out)
        np.testing.assert_array_equal(out, np.concatenate([e[0], v[0]]))
        np.testing.assert_array_equal(bias, sensor.bias[0])


def test_current_kernels_are_their_numpy_twins():
    p = CurrentParams(speed=0.1, direction=0.7, time_constant=5.0, speed_sigma=0.05, direction_sigma=0.2,
                      speed_limits=(0.05, 0.13), gradient=[[0.01, 0.002], [0.002, -0.01]], origin=[1.0, -2.0])
    cur = Current(p, np.random.default_rng(2))
    dt = 0.01
    phi = math.exp(-dt / p.time_constant)
    params = np.array([p.speed, p.direction, p.speed_sigma, p.direction_sigma, *p.speed_limits, phi,
                       math.sqrt(max(0.0, 1.0 - phi * phi))])
    state, draws = np.array([cur._dv, cur._db]), np.random.default_rng(9)
    cur._rng = np.random.default_rng(9)
    d, out = np.zeros(2), np.zeros(2)
    for _ in range(500):
        cur.step(dt)
        fk.current_step(state, params, draws.standard_normal(2))
        xy = np.random.default_rng(len(state)).normal(size=2) * 30
        fk.current_velocity(state, params, p.gradient, p.origin, xy, d, out)
        np.testing.assert_array_equal(out, cur.velocity(0.0, xy[None])[0])


def _realistic_sim(name="paper_fig10_12_tsm_realistic"):
    return Simulation(load(name), compiled=False)


def test_wind_and_wave_kernels_are_their_numpy_twins():
    from usv_mj.fastloop_plan import PlantLoop
    sim = _realistic_sim()
    plan = PlantLoop(sim)
    env = sim.environment
    wind = next(m for m, _ in env.forces if type(m).__name__ == "Wind")
    sea = next(m for m, _ in env.forces if type(m).__name__ == "Waves")
    order, members, mode, omega, phase, amplitude, gm, wparams, coef, scratch = plan.wnd
    vmembers, comp, fkk, drift, hull, flags, force, *_ = plan.wav
    vscratch = np.zeros((5, comp.shape[1]))
    rng = np.random.default_rng(4)
    out = np.zeros(3)
    for _ in range(300):
        t = rng.uniform(0, 500)
        eta, nu = rng.normal(size=3) * [20, 20, 4], rng.normal(size=3) * 0.5
        v = wparams[2] + fk.wind_gust(t, mode, omega, phase, amplitude, gm[0], scratch)
        assert v == wind.speed + float(wind.gust(t))
        fk.wind_load(eta[2], nu[0], nu[1], v * wparams[3], v * wparams[4], coef[0], out)
        np.testing.assert_array_equal(out, wind.force(t, eta[None], nu[None])[0])
        fk.wave_force(t, eta, comp, fkk[0], drift[0], hull[0], flags, vscratch, out)
        np.testing.assert_array_equal(out, 0.0 + sea.force(t, eta[None])[0])


# --- whole runs: compiled plant loop against the Python loop ------------------------------------
_REALISTIC = open(resolve("paper_fig10_12_tsm_realistic")).read()
_FIELD = {"current": r'^  \{ kind = "current".*$', "wind": r'^  \{ kind = "wind".*$', "waves": r'^  \{ kind = "waves".*$'}


def _variant(keep, replace=None, text=_REALISTIC):
    """paper_fig10_12_tsm_realistic with only the kinds in ``keep`` (thrusters, sensors, current,
    wind, waves); ``replace`` maps a kind to its new TOML line."""
    replace = replace or {}
    if "sensors" not in keep:
        text = re.sub(r"^sensors = .*$", "", text, flags=re.M)
    if "thrusters" not in keep:
        text = re.sub(r"^actuators = .*$", "", text, flags=re.M)
    for kind, pattern in _FIELD.items():
        text = re.sub(pattern, ("  " + replace[kind] + ",") if kind in replace else "" if kind not in keep else r"\g<0>",
                      text, flags=re.M)
    return parse(text)


def _assert_same(scenario, duration):
    fast, slow = Simulation(scenario), Simulation(scenario, compiled=False)
    a, b = fast.run(duration), slow.run(duration)
    control = int(round(duration / fast.control_dt))
    # Every control period ran compiled but the run's first (which starts the TV) ...
    assert fast.plant_periods == control, (fast.plant_periods, control)
    # ... and the block wrote every record but the first and the last (no physics after it), whose
    # control step ran compiled too.
    assert fast.plant_records == len(a.arrays["t"]) - 2
    assert fast.plant_log_steps == 1
    assert not hasattr(slow, "plant_periods")
    assert a.arrays.keys() == b.arrays.keys()
    for key in a.arrays:
        assert np.array_equal(a.arrays[key], b.arrays[key], equal_nan=True), key
    np.testing.assert_array_equal(a.total_variation, b.total_variation)
    return fast, slow


@pytest.mark.parametrize("keep", [("thrusters",), ("sensors",), ("current",), ("wind",), ("waves",)])
def test_each_kind_alone_is_bit_identical(keep):
    _assert_same(_variant(keep), 2.0)


@pytest.mark.parametrize("kind, line", [
    ("current", '{ kind = "current", speed = 0.05, direction_deg = 30, time_constant = 8, speed_sigma = 0.02, '
                'direction_sigma_deg = 10, gradient = [[0.002, 0.001], [0.001, -0.002]], origin = [1.0, 1.0] }'),
    ("wind", '{ kind = "wind", speed = 2.0, direction_deg = 200, gusts = "gauss_markov", time_constant = 3 }'),
    ("waves", '{ kind = "waves", spectrum = "pm", hs = 0.02, tp = 0.7, spreading = "none", drift = false }'),
])
def test_field_variants_with_random_streams_are_bit_identical(kind, line):
    """A varying current and a Gauss-Markov gust draw from the scenario stream between the
    sensors' draws: the compiled block's pre-drawn normals keep the Python loop's order."""
    _assert_same(_variant(("thrusters", "sensors", "current", "wind", "waves"), {kind: line}), 2.0)


@pytest.mark.parametrize("name", ["paper_fig10_12_tsm_realistic", "paper_fig07_09_backstepping_realistic",
                                  "station_keeping_storm", "station_keeping_storm_antiwindup"])
def test_realistic_scenarios_are_bit_identical(name):
    _assert_same(load(name), 3.0)


def test_the_grouped_wave_kernel_is_numpys_matrix_product():
    """Waves.force of several vessels with one hull forms (m, K) @ (K,) products (BLAS dgemv, whose
    bits differ from m dot products): fastloop_kernels.wave_forces repeats them."""
    from usv_mj.fastloop_plan import PlantLoop
    sim = _realistic_sim("station_keeping_storm")
    sea = next(m for m, _ in sim.environment.forces if type(m).__name__ == "Waves")
    vmembers, comp, fkk, drift, hull, flags, force, *_ = PlantLoop(sim).wav
    rng = np.random.default_rng(6)
    differ = 0
    for m in (2, 3, 5, 8):
        mats, y, out = np.zeros((5, m, comp.shape[1])), np.zeros(m), np.zeros((m, 3))
        for _ in range(40):
            t, eta = rng.uniform(0, 500), rng.normal(size=(m, 3)) * [20, 20, 4]
            fk.wave_forces(t, eta, np.arange(m), comp, fkk[0], drift[0], hull[0], flags, mats, y, out)
            np.testing.assert_array_equal(out, 0.0 + sea.force(t, eta))
            rows = np.array([0.0 + sea.force(t, eta[r:r + 1])[0] for r in range(m)])
            differ += not np.array_equal(out, rows)
    assert differ == 160  # every time: the matrix product's bits are not the m dot products' (wave_force per vessel)


_FLEET_IN_WAVES = """
name = "fleet_in_waves"
[simulation]
duration = 4.0
timestep = 0.001
log_rate = 50.0
control_rate = 100.0
{vessels}
"""
_SEA = ('disturbance = [{{ kind = "waves", spectrum = "jonswap", hs = 0.02, tp = 0.9, direction_deg = 170 }}, '
        '{{ kind = "wind", speed = 3.0, direction_deg = 185, gusts = "harris" }}]')


def _fleet_in_waves(models):
    vessels = []
    for i, model in enumerate(models):
        vessels.append(f"""[[vessels]]
name = "usv{i}"
{f'model = "{model}"' if model else ""}
eta0 = [{4.0 * i}, {(-1) ** i * 1.5}, 0.3]
reference = {{ kind = "circle", radius = 6.0, speed = 0.2, center = [{4.0 * i}, -6.0] }}
observer = {{ kind = "ftdo" }}
controller = {{ kind = "ftfism" }}
{_SEA.format()}
""")
    return parse(_FLEET_IN_WAVES.format(vessels="\n".join(vessels)), str(resolve("head_on")))


@pytest.mark.parametrize("hulls", [1, 2])
def test_a_fleet_in_waves_is_bit_identical(hulls, tmp_path):
    """One sea and one wind on three vessels: one hull (one (3, K) product per load) or two
    (the two CyberShip II as a pair; the harbour USV, in fresh water as one sea needs, alone: a
    dot product)."""
    import shutil
    models = (None, None, None)
    if hulls == 2:
        folder = tmp_path / "harbour_usv"
        shutil.copytree(ROOT / "examples" / "vessels" / "harbour_usv", folder)
        toml = folder / "vessel.toml"
        text = toml.read_text()
        assert "rho = 1025.0" in text
        toml.write_text(text.replace("rho = 1025.0", "rho = 1000.0", 1))
        models = (None, str(folder), None)
    fast, _ = _assert_same(_fleet_in_waves(models), 2.0)
    groups = np.diff(fast._compiled_block().wav[8])
    assert sorted(groups.tolist()) == ([3] if hulls == 1 else [1, 2])


def test_a_contact_mid_block_keeps_the_random_stream():
    """head_on with noisy sensors: blocks end early on the contact; the generator is rewound to the
    draws used, so the run stays the Python loop's."""
    text = open(resolve("head_on")).read()
    text = re.sub(r"^(\[\[vessels\]\]\n)", r"\1sensors = { gnss_sigma = 0.005, latency = 0.02 }\n", text, flags=re.M)
    fast, slow = _assert_same(parse(text), 25.0)
    assert fast.contacts.events and fast.contacts.events == slow.contacts.events


@pytest.mark.parametrize("name", ["paper_fig10_12_tsm_realistic", "station_keeping_storm"])
def test_a_run_after_reset_repeats_the_first(name):
    sim = Simulation(load(name))
    first = sim.run(1.5).arrays
    sim.reset()
    again = sim.run(1.5).arrays
    for key in first:
        assert np.array_equal(first[key], again[key], equal_nan=True), key


def test_the_compiled_loops_load_from_numbas_cache_in_a_new_process():
    """The plant loop is specialized per kernel pair into generated modules (usv_mj/fastloop_cache.py)
    that numba caches: a second process compiles nothing (both scenarios here share one pair and
    one signature, with and without the real plant)."""
    import os
    import subprocess
    import sys
    script = (
        "from usv_mj.scenario import load\nfrom usv_mj.sim import Simulation\nfrom usv_mj import fastloop_cache\n"
        "for name in ('paper_fig10_12_tsm', 'paper_fig10_12_tsm_realistic'):\n"
        "    Simulation(load(name)).run(0.05)\n"
        "stats = [f.stats for f in fastloop_cache._LOADED.values()]\n"
        "print(len(stats), sum(sum(s.cache_hits.values()) for s in stats), sum(sum(s.cache_misses.values()) for s in stats))\n")
    env = dict(os.environ, MUJOCO_GL="egl")
    runs = [subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, check=True)
            for _ in range(2)]
    loops, hits, misses = (int(v) for v in runs[1].stdout.split())
    assert (loops, hits, misses) == (1, 1, 0), runs[1].stdout + runs[1].stderr


@pytest.mark.parametrize("base", ["paper_fig10_12_tsm", "paper_fig10_12_tsm_realistic"])
def test_the_truth_fed_oracle_is_bit_identical(base):
    """ftdo_oracle reads the true Delta (mj_forward) before every update, in the block too."""
    text = re.sub(r"^observer = .*$", 'observer = { kind = "ftdo_oracle" }', open(resolve(base)).read(), flags=re.M)
    fast, _ = _assert_same(parse(text), 2.0)
    assert fast._needs_truth


def _groups_variant():
    """paper_fig13_15_formation with three groups (backstepping + eso, tsm + ftdo, the rest as is)
    and a noisy sensor and thrusters on one vessel."""
    lines = open(resolve("paper_fig13_15_formation")).read().splitlines()
    out, vessel = [], -1
    for line in lines:
        if line.startswith("[[vessels]]"):
            vessel += 1
        if vessel == 0 and line.startswith("controller ="):
            line = 'controller = { kind = "backstepping" }'
        if vessel == 0 and line.startswith("observer ="):
            line = 'observer = { kind = "eso" }\nsensors = { gnss_sigma = 0.01, latency = 0.02 }'
        if vessel == 1 and line.startswith("controller ="):
            line = 'controller = { kind = "tsm" }\nactuators = { kind = "thrusters" }'
        out.append(line)
    return parse("\n".join(out))


def test_several_groups_are_bit_identical():
    scenario = _groups_variant()
    fast, _ = _assert_same(scenario, 2.0)
    assert len(fast.groups) == 3

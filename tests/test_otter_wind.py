"""Wind on a 6-DOF vessel (the Otter's [wind] areas): Fossen's small-craft loads in the horizontal
plane, mirrored to FRD, through ``Plant._forces6``; refused on a 6-DOF vessel file without [wind]."""
from __future__ import annotations

import numpy as np
import pytest

from usv_mj import scenario as sc
from usv_mj import vessels
from usv_mj.sim import Simulation

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


def _otter(wind: str, duration: float = 60.0, model: str = "otter") -> str:
    return f"""
name = "otter_wind"
[simulation]
duration = {duration}
timestep = 0.001
log_rate = 10.0
control_rate = 50.0
[[vessels]]
name = "otter0"
model = "{model}"
eta0 = [0.0, 0.0, 0.3]
controller = {{ kind = "open_loop", propeller_speed = [[0.0, 60.0, 30.0]] }}
disturbance = [{{ kind = "current", speed = 0.0 }}{wind}]
"""


_GUSTY = ', { kind = "wind", speed = 6.0, direction_deg = 140, gusts = "harris", n_harmonics = 50 }'


def test_the_otters_wrench_is_the_planar_wind_load_mirrored_to_frd():
    """After each control step's environment update, coupling6.external_force = [X, -Y, 0, 0, 0, -N]
    of the wind model's body FLU load at that instant's planar state, exactly."""
    sim = Simulation(sc.parse(_otter(_GUSTY, 3.0)))
    wind = next(m for m, _ in sim.environment.forces)
    checked = 0
    for k in range(150):  # 3 s of 20 ms control periods, turning in the gusts
        t = sim.data.time
        eta, nu = sim.state()
        sim.step_control(t)
        expected = wind.force(t, eta, nu)[0]
        np.testing.assert_array_equal(sim.plant.coupling6.external_force[0],
                                      [expected[0], -expected[1], 0.0, 0.0, 0.0, -expected[2]])
        checked += np.abs(expected).min() > 0.01
        for _ in range(sim.substeps):
            __import__("mujoco").mj_step(sim.model, sim.data)
    assert checked > 100  # every component was loaded, not zeros compared with zeros


def _surge(wind_speed: float) -> tuple[float, float]:
    """(steady u [m/s], the wind's surge load X [N] then) of the Otter, shafts at rest, a wind along +x."""
    wind = f', {{ kind = "wind", speed = {wind_speed}, direction_deg = 0 }}' if wind_speed else ""
    text = _otter(wind, 20.0).replace("[[0.0, 60.0, 30.0]]", "[[0.0, 0.0, 0.0]]").replace("[0.0, 0.0, 0.3]", "[0.0, 0.0, 0.0]")
    sim = Simulation(sc.parse(text))
    result = sim.run()
    nu = result.arrays["nu"][:, 0]
    assert np.abs(nu[-10:, 0] - nu[-1, 0]).max() < 1e-4  # steady
    u = float(nu[-1, 0])
    if not wind_speed:
        return u, 0.0
    model = next(m for m, _ in sim.environment.forces)
    eta, nu_now = sim.state()
    return u, float(model.force(sim.data.time, eta, nu_now)[0, 0])


def test_a_wind_from_astern_adds_the_surge_speed_its_load_over_the_linear_damping_gives():
    """Surge is linear in Fossen's Otter (X_u = -F_max / U_max): the steady speed in a wind along the
    course minus the one without (the payload's trim creep, 0.083 m/s) is X_wind / -X_u, to the
    trim's coupling (measured 0.48 %: 0.10179 against 0.10131 m/s at 8 m/s)."""
    definition = vessels.get("otter")
    x_u = definition.hull.D[0, 0]  # F_max / U_max = 77.55 N s/m
    u0, _ = _surge(0.0)
    u1, x_wind = _surge(8.0)
    assert u0 == pytest.approx(0.083, abs=0.001)
    assert x_wind > 5.0
    assert u1 - u0 == pytest.approx(x_wind / x_u, rel=1e-2)


def test_the_otter_in_wind_runs_compiled():
    """The compiled 6-DOF block covers the wind (bit for bit: tests/test_fastloop_plant6.py)."""
    from usv_mj.fastloop_plan6 import PlantLoop6
    sim = Simulation(sc.parse(_otter(_GUSTY, 1.0)))
    assert isinstance(sim._compiled_block(), PlantLoop6)


def test_wind_on_a_6dof_vessel_without_wind_areas_is_refused_naming_the_key(tmp_path):
    folder = tmp_path / "boat6"
    folder.mkdir()
    (folder / "vessel.toml").write_text((ROOT / "examples" / "vessels" / "boat6" / "vessel.toml").read_text())
    assert vessels.load(folder).wind is None
    text = _otter(', { kind = "wind", speed = 3.0 }', 1.0, model=str(folder))
    with pytest.raises(sc.ScenarioError, match=r"vessels\[0\]\.disturbance\[1\]\.kind = 'wind': expected no wind on "
                                                r"vessel 'boat6': its vessel file .* has no \[wind\] section"):
        sc.parse(text)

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
    """After each control step's environment update, coupling6.external_force = [X, -Y, 0, H_L (-Y),
    -H_F X, -N] of the wind model's body FLU load at that instant's planar state, exactly (the surge
    and sway loads at the heights of [wind] above the CO: r x F, r = (0, 0, -H) in FRD)."""
    sim = Simulation(sc.parse(_otter(_GUSTY, 3.0)))
    wind = next(m for m, _ in sim.environment.forces)
    h_f, h_l = vessels.get("otter").wind.H_F, vessels.get("otter").wind.H_L
    assert (h_f, h_l) == (0.29, 0.21)
    checked = 0
    for k in range(150):  # 3 s of 20 ms control periods, turning in the gusts
        t = sim.data.time
        eta, nu = sim.state()
        sim.step_control(t)
        expected = wind.force(t, eta, nu)[0]
        np.testing.assert_array_equal(sim.plant.coupling6.external_force[0],
                                      [expected[0], -expected[1], 0.0, h_l * -expected[1], -h_f * expected[0],
                                       -expected[2]])
        checked += np.abs(expected).min() > 0.01
        for _ in range(sim.substeps):
            __import__("mujoco").mj_step(sim.model, sim.data)
    assert checked > 100  # every component was loaded, not zeros compared with zeros


def _surge(wind_speed: float, model: str) -> tuple[float, float]:
    """(steady u [m/s], the wind's surge load X [N] then) of the Otter, shafts at rest, a wind along +x."""
    wind = f', {{ kind = "wind", speed = {wind_speed}, direction_deg = 0 }}' if wind_speed else ""
    text = _otter(wind, 20.0, model=model).replace("[[0.0, 60.0, 30.0]]", "[[0.0, 0.0, 0.0]]").replace("[0.0, 0.0, 0.3]", "[0.0, 0.0, 0.0]")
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


def test_a_wind_from_astern_adds_the_surge_speed_its_load_over_the_linear_damping_gives(tmp_path):
    """Surge is linear in Fossen's Otter (X_u = -F_max / U_max): the steady speed in a wind along the
    course minus the one without (the payload's trim creep, 0.083 m/s) is X_wind / -X_u, to the
    trim's coupling (measured 0.48 %: 0.10179 against 0.10131 m/s at 8 m/s), with the surge load at
    the CO (H_F = 0: the bundled H_F's trim moment changes the payload's creep, +3.5 %)."""
    definition = vessels.get("otter")
    x_u = definition.hull.D[0, 0]  # F_max / U_max = 77.55 N s/m
    at_co = _otter_copy(tmp_path, H_F=0.0)
    u0, _ = _surge(0.0, at_co)
    u1, x_wind = _surge(8.0, at_co)
    assert u0 == pytest.approx(0.083, abs=0.001)
    assert x_wind > 5.0
    print(f"surge gain of an 8 m/s wind from astern: {u1 - u0:.5f} m/s, X_wind / -X_u {x_wind / x_u:.5f} m/s "
          f"({(u1 - u0) / (x_wind / x_u) - 1:+.2%})")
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


def _otter_copy(tmp_path, **wind) -> str:
    """A copy of models/otter with its [wind] keys replaced (e.g. H_L=0.5); the folder's path."""
    folder = tmp_path / ("otter_" + "_".join(f"{k}{v}" for k, v in wind.items()))
    folder.mkdir()
    for item in (ROOT / "models" / "otter").iterdir():
        if item.is_file():
            (folder / item.name).write_bytes(item.read_bytes())
    lines = (folder / "vessel.toml").read_text().splitlines()
    for key, value in wind.items():
        (at,) = [i for i, line in enumerate(lines) if line.startswith(f"{key} = ")]
        lines[at] = f"{key} = {value}"
    (folder / "vessel.toml").write_text("\n".join(lines) + "\n")
    return str(folder)


def _heel(h_l: float, tmp_path) -> tuple[float, float]:
    """(steady roll phi [rad], the wind's heel moment K [N m]) of an Otter copy with [wind] H_L = h_l,
    shafts at rest, in an 8 m/s beam wind (towards +y world: port)."""
    folder = _otter_copy(tmp_path, H_L=h_l)
    scenario = _otter(', { kind = "wind", speed = 8.0, direction_deg = 90 }', 20.0, model=folder)
    sim = Simulation(sc.parse(scenario.replace("[[0.0, 60.0, 30.0]]", "[[0.0, 0.0, 0.0]]").replace(
        "[0.0, 0.0, 0.3]", "[0.0, 0.0, 0.0]")))
    result = sim.run()
    phi = result.arrays["eta6"][:, 0, 3]
    assert np.ptp(phi[-20:]) < 1e-5  # steady
    return float(phi[-1]), float(sim.plant.coupling6.external_force[0, 3])


def test_a_beam_wind_heels_the_otter_by_its_moment_over_the_roll_restoring(tmp_path):
    """Roll is restored by Fossen's linear G44 less the payload's weight, which heels with the hull
    (g_0 = R^T [0, 0, m_p g] at r_p: a roll moment -z_p m_p g sin(phi), z_p = -0.35 m above the CO):
    the steady heel with the sway load at H_L = 0.5 m above the CO minus the one at the CO is
    K / (G44 + z_p m_p g) (measured -0.0120439 against -0.0120514 rad: 0.06 %)."""
    hull = vessels.get("otter").hull
    g44 = hull.G[3, 3] + hull.params.r_p[2] * hull.params.m_p * hull.params.g
    phi0, k0 = _heel(0.0, tmp_path)
    phi1, k1 = _heel(0.5, tmp_path)
    assert k0 == 0.0 and k1 < -1.0  # the wind pushes to port (FRD y < 0): heel to port, K < 0
    print(f"heel of an 8 m/s beam wind, sway load 0.5 m up: {phi1 - phi0:.7f} rad, K / (G44 + z_p m_p g) "
          f"{k1 / g44:.7f} rad ({(phi1 - phi0) / (k1 / g44) - 1:+.3%})")
    assert phi1 - phi0 == pytest.approx(k1 / g44, rel=2e-3), (phi1 - phi0, k1 / g44)

"""A sea on a 6-DOF hull in a scenario: the same components the planar hulls and the rendered
surface use (``Waves.elevation``, world frame z up) move the Otter (``Plant._forces6`` routes
``Waves6.force6`` into ``Coupling6.external_force``), at the hull's own position.

A long regular wave (omega = 0.785 rad/s, far below the Otter's heave resonance ~9 rad/s) makes
the hull follow the elevation under it almost quasi-statically: the check is made against the
elevation at the hull's world position, and against the mirrored point (x, -y) that a frame slip
between world and NED would use, which must be clearly worse."""
import numpy as np

from usv_mj import scenario as scenario_mod
from usv_mj.sim import Simulation

_SCENARIO = """
name = "otter_regular_wave"
[simulation]
duration = 40.0
timestep = 0.001
log_rate = 20.0
control_rate = 20.0
settle_after = 0.0
seed = 3
[[vessels]]
name = "otter0"
model = "otter"
eta0 = [0.0, 12.0, 0.0]
controller = { kind = "open_loop", propeller_speed = [[0.0, 0.0, 0.0]] }
disturbance = { kind = "waves", hs = 0.4, tp = 8.0, direction_deg = 90.0, spreading = "none", n_frequencies = 1, n_directions = 1 }
"""


def _run(text):
    sim = Simulation(scenario_mod.parse(text, "test"))
    result = sim.run()
    return sim, result.arrays


def test_long_wave_heave_follows_the_elevation_at_the_hull():
    sim, a = _run(_SCENARIO)
    sea = sim.environment.forces[0][0]
    t, eta6 = a["t"], a["eta6"][:, 0]
    keep = t >= 10.0                                  # after the start-up transient (z = 0, level)
    t, x, y, z = t[keep], eta6[keep, 0], eta6[keep, 1], eta6[keep, 2]
    true = sea.elevation(t, np.stack([x, y], axis=-1))
    mirrored = sea.elevation(t, np.stack([x, -y], axis=-1))
    heave = z - z.mean()
    amp = np.sqrt(2.0) * true.std()
    err_true = np.sqrt(np.mean((heave - (true - true.mean())) ** 2)) / amp
    err_mirror = np.sqrt(np.mean((heave - (mirrored - mirrored.mean())) ** 2)) / amp
    # measured: amplitude 0.142 m, heave/elevation std ratio 0.9992, correlation 0.9961, RMS
    # misfit 0.0625 of the amplitude (the heave damping's phase lag), 0.944 at the mirrored point
    assert abs(heave.std() / true.std() - 1.0) < 0.01
    assert np.corrcoef(heave, true)[0, 1] > 0.99
    assert err_true < 0.1, err_true
    assert err_mirror > 5 * err_true, (err_true, err_mirror)


def test_flat_water_leaves_no_wave_motion():
    flat = _SCENARIO.replace('disturbance = { kind = "waves", hs = 0.4, tp = 8.0, direction_deg = 90.0, '
                             'spreading = "none", n_frequencies = 1, n_directions = 1 }', "")
    sim, a = _run(flat)
    assert not sim.environment.forces
    z = a["eta6"][:, 0, 2]
    # after settling, heave is the hydrostatic rest (Fossen's payload: 0.0379 m down) and steady
    late = z[a["t"] >= 10.0]
    assert np.ptp(late) < 1e-6, np.ptp(late)


def test_the_planar_box_load_is_not_computed_for_a_6dof_hull():
    """The sea's planar box loads are for planar hulls; a 6-DOF hull's box (its strips' outline,
    kept so one sea serves both) has none: ``Waves.force`` gives zeros there, force6 is its load."""
    sim = Simulation(scenario_mod.parse(_SCENARIO, "test"))
    sea, index = sim.environment.forces[0]
    assert not sea.hull.planar_loads
    eta = np.array([[0.0, 12.0, 0.3]])
    assert np.array_equal(sea.force(3.0, eta), np.zeros((1, 3)))

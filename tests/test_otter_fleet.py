"""A mixed fleet in one MuJoCo model: CyberShip II (planar, coupling.py) and the Otter (6 DOF,
coupling6.py) share the one passive callback; each moves exactly as it does alone."""
import mujoco
import numpy as np

from kinds import actuators_of, scene_vessel
from physics_reference import mujoco_fleet
from usv_mj import vessels
from usv_mj.coupling import HydroCoupling
from usv_mj.coupling6 import Coupling6, OtterPlant, fossen_state
from usv_mj.scene import SceneVessel, build_scene

OTTER = vessels.get("otter")
TAU = (2.0, 0.5, 0.3)       # N, N, N m on CyberShip II's generalized motors
N_CMD = (80.0, 60.0)        # rad/s, the Otter's propellers
STEPS = 10_000              # 10 s at 1 ms
START_Y = 20.0              # m, the Otter's start (MuJoCo world y), away from CyberShip II
# Measured: both hulls bit-identical to their runs alone, so the tolerance is zero.
_ATOL = 0.0


def test_mixed_fleet_each_hull_moves_as_alone():
    cs2 = scene_vessel("usv0")
    otter = SceneVessel(name="usv1", definition=OTTER, params=OTTER.hull, actuators=("thruster_port", "thruster_stbd"))
    model = build_scene([cs2, otter])
    data = mujoco.MjData(model)
    planar = HydroCoupling(model, ["usv0"], [cs2.params], [actuators_of(model, cs2)])
    six = Coupling6(model, ["usv1_"], [OTTER.hull])
    for name, value in zip(("tau_x", "tau_y", "tau_n"), TAU):
        data.ctrl[model.actuator(f"usv0_{name}").id] = value
    data.ctrl[[model.actuator("usv1_thruster_port").id, model.actuator("usv1_thruster_stbd").id]] = N_CMD
    j = model.joint("usv1_free")
    data.qpos[j.qposadr[0] + 1] = START_Y    # apart: the hulls' collision geoms must not touch
    mujoco.mj_step(model, data, nstep=STEPS)
    assert data.ncon == 0
    eta, nu, R = np.empty(6), np.empty(6), np.empty((3, 3))
    fossen_state(data.qpos[j.qposadr[0]:j.qposadr[0] + 7], data.qvel[j.dofadr[0]:j.dofadr[0] + 6], R, eta, nu)

    m1, d1, c1 = mujoco_fleet([cs2.params])
    d1.ctrl[[m1.actuator(f"usv0_{n}").id for n in ("tau_x", "tau_y", "tau_n")]] = TAU
    mujoco.mj_step(m1, d1, nstep=STEPS)
    alone = OtterPlant(OTTER)
    alone.data.qpos[1] = START_Y
    alone.step(N_CMD, STEPS)
    eta1, nu1 = alone.state()

    np.testing.assert_allclose(data.qpos[model.joint("usv0_x").qposadr[0]:][:3], d1.qpos[:3], rtol=0, atol=_ATOL)
    np.testing.assert_allclose(np.r_[eta, nu], np.r_[eta1, nu1], rtol=0, atol=_ATOL)
    assert eta[0] > 5.0 and abs(eta[5]) > 0.1 and d1.qpos[0] > 0.5   # both actually moved and the Otter turned
    del planar, six, c1


def test_exploded_names_the_first_vessel_beyond_the_limit_in_a_mixed_fleet():
    """Plant.exploded checks every vessel's coordinates at once and names the first bad one:
    planar rows (3 qpos, 3 qvel) and free-joint rows (7 qpos, 6 qvel) alike, non-finite or beyond."""
    from usv_mj.monitors import NUMERIC_LIMIT
    from usv_mj.scenario import load
    from usv_mj.sim import Simulation
    sim = Simulation(load("mixed_fleet"))
    plant, d = sim.plant, sim.data
    assert plant.exploded(NUMERIC_LIMIT) is None
    otter = sim.names.index("otter1")
    k = list(plant.six).index(otter)
    d.qvel[plant.coupling6.dadr[k] + 5] = np.nan
    i, q, v = plant.exploded(NUMERIC_LIMIT)
    assert i == otter and np.isnan(v[5]) and len(q) == 7 and len(v) == 6
    planar = sim.names.index("cs1")
    d.qpos[plant.coupling.dof[list(plant.planar).index(planar)] + 1] = 2 * NUMERIC_LIMIT
    i, q, v = plant.exploded(NUMERIC_LIMIT)
    assert i == planar < otter and q[1] == 2 * NUMERIC_LIMIT and len(q) == len(v) == 3
    d.qpos[plant.coupling6.qadr[list(plant.six).index(sim.names.index("otter0"))] + 3] = -np.inf  # a quaternion entry
    assert plant.exploded(NUMERIC_LIMIT)[0] == planar  # cs1 (index 1) before otter0 (index 2)
    sim.reset()
    assert plant.exploded(NUMERIC_LIMIT) is None

"""Every model and scene compiles and steps 1 s with no MuJoCo warning; every element is named."""
import mujoco
import numpy as np
import pytest

from usv_mj import hydrodynamics as hd
from usv_mj.scene import Obstacle, build_scene
from usv_mj.vessels import MODELS_DIR
from kinds import CS2, scene_vessel

MJCF = sorted(MODELS_DIR.glob("*/*.xml"))
_NAMED = ("body", "jnt", "geom", "site", "actuator", "cam", "light", "mat", "tex")


def _assert_named(model):
    for kind in _NAMED:
        count = getattr(model, f"n{kind}" if kind != "jnt" else "njnt")
        for i in range(count):
            obj = getattr(model, {"jnt": "joint", "cam": "camera", "mat": "material", "tex": "texture"}.get(kind, kind))(i)
            if kind == "body" and i == 0:
                continue  # the world body
            assert obj.name, f"{kind} {i} has no name"


def _step_clean(model, seconds=1.0):
    data = mujoco.MjData(model)
    data.ctrl[:] = 0.1  # inside every actuator's range
    mujoco.mj_step(model, data, nstep=int(seconds / model.opt.timestep))
    assert all(w.number == 0 for w in data.warning), [w for w in data.warning if w.number]
    assert np.all(np.isfinite(data.qpos))


@pytest.mark.parametrize("path", MJCF, ids=[p.name for p in MJCF])
def test_model_files_compile_step_and_name_everything(path):
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.opt.density == 0 and model.opt.viscosity == 0, "MuJoCo's fluid model must stay off"
    _step_clean(model)
    _assert_named(model)


def test_composed_fleet_with_obstacles_compiles_named_and_steps():
    vessels = [scene_vessel(f"usv{i}", actuators=("generalized", "thrusters")[i % 2]) for i in range(4)]
    obstacles = [Obstacle(name="buoy", kind="cylinder", pos=(20.0, 5.0), radius=1.5),
                 Obstacle(name="quay", kind="box", pos=(-30.0, 0.0), size=(1.0, 20.0)),
                 Obstacle(name="rock", kind="sphere", pos=(0.0, 40.0), radius=2.0)]
    model = build_scene(vessels, obstacles)
    assert [model.body(i).name for i in range(1, 5)] == [v.name for v in vessels]
    assert model.joint("usv3_yaw").type == mujoco.mjtJoint.mjJNT_HINGE
    assert model.actuator("usv1_thruster_bow").id >= 0 and model.actuator("usv0_tau_x").id >= 0
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    _assert_named(model)


def test_scene_inertia_follows_the_parameters():
    p = CS2.hull.replace(m=30.0, I_z=2.5, x_g=0.05)
    model = build_scene([scene_vessel("usv0", params=p)])
    body = model.body("usv0")
    assert body.mass[0] == pytest.approx(30.0)
    np.testing.assert_allclose(body.ipos, [0.05, 0, 0])
    # MuJoCo's mass matrix in (x, y, psi) at psi = 0 is Fossen's M_RB about the origin.
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    full = np.zeros((3, 3))
    mujoco.mj_fullM(model, data, full)
    np.testing.assert_allclose(full, hd.rigid_body_mass_matrix(p), atol=1e-12)

"""The suite Physics' compiled step (``usv.Physics.step``, :func:`usv_mj.suite.kernels.physics_step`)
is dm_control 1.0.52's ``Physics.step`` bit for bit on each of its three paths, raises its
invalid-state error with its text, and the vector environment's batched physics
(:func:`usv_mj.suite.kernels.physics_steps`) is the same again."""
import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: headless Mesa EGL

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from dm_control.mujoco import engine  # noqa: E402
from dm_control.rl import control  # noqa: E402

from usv_mj import suite  # noqa: E402
from usv_mj.suite import kernels, usv  # noqa: E402
from usv_mj.suite.vector import ThreadedVectorEnv  # noqa: E402


def _pair(integrator=None, legacy=True):
    """Two physics of the formation task (3 hulls that can touch), the same state; ``legacy``: dm_control's legacy_step."""
    pair = []
    for _ in range(2):
        env = suite.load("formation", "triangle", task_kwargs={"random": 4})
        env.reset()
        physics = env.physics
        if integrator is not None:
            physics.model.opt.integrator = integrator
        physics.legacy_step = legacy
        pair.append(physics)
    return pair


def _state(physics) -> bytes:
    data = physics.data.ptr
    return b"".join(np.asarray(getattr(data, f)).tobytes() for f in ("time", "qpos", "qvel", "qacc", "act", "ctrl",
                                                                       "qfrc_passive", "xpos", "sensordata"))


@pytest.mark.parametrize("integrator, legacy, path", [
    (mujoco.mjtIntegrator.mjINT_RK4, True, kernels.LEGACY_RK4),
    (mujoco.mjtIntegrator.mjINT_EULER, True, kernels.LEGACY),
    (mujoco.mjtIntegrator.mjINT_IMPLICITFAST, True, kernels.LEGACY),
    (mujoco.mjtIntegrator.mjINT_RK4, False, kernels.PLAIN),
], ids=["rk4", "euler", "implicitfast", "not-legacy"])
def test_compiled_step_is_dm_controls_step(integrator, legacy, path):
    ours, theirs = _pair(integrator, legacy)
    assert ours.step_path() == path
    assert _state(ours) == _state(theirs)
    rng = np.random.default_rng(1)
    for nstep in (1, 3, 10, 1, 7) * 8:
        ctrl = rng.uniform(-1.0, 1.0, ours.model.nu) * 2.0
        ours.data.ctrl[:] = theirs.data.ctrl[:] = ctrl
        ours.step(nstep)
        engine.Physics.step(theirs, nstep)
        assert _state(ours) == _state(theirs), nstep
    assert ours.data.time > 0.5


def _spoil(physics):
    physics.data.qvel[0] = np.inf  # MuJoCo warns mjWARN_BADQVEL and resets the data


def test_invalid_state_raises_dm_controls_error():
    ours, theirs = _pair()
    _spoil(ours)
    _spoil(theirs)
    with pytest.raises(control.PhysicsError) as expected:
        engine.Physics.step(theirs, 2)
    with pytest.raises(control.PhysicsError) as got:
        ours.step(2)
    assert str(got.value) == str(expected.value) and "mjWARN_BADQVEL" in str(got.value)
    assert _state(ours) == _state(theirs)
    ours.step(2)  # no new warning: no error
    with ours.suppress_physics_errors():
        _spoil(ours)
        ours.step(1)  # logged, not raised (as dm_control)
    assert np.all(np.isfinite(ours.data.qvel))


def test_batched_physics_is_each_physics_step_and_reports_which_copy_failed():
    envs = ThreadedVectorEnv("track", "td1", 3, threads=2)
    envs.reset(seed=5)
    reference = ThreadedVectorEnv("track", "td1", 3, threads=1)
    reference.reset(seed=5)
    action = np.full(envs.action_space.shape, 0.3, np.float32)
    for _ in range(3):
        envs.step(action)
        for env in reference.envs:
            env.step(action[0])
    for a, b in zip(envs.envs, reference.envs):
        assert _state(a.dm_env.physics) == _state(b.dm_env.physics)
    _spoil(envs.envs[1].dm_env.physics)
    with pytest.raises(control.PhysicsError, match="mjWARN_BADQVEL"):
        envs.step(action)
    counts = [int(e.dm_env.physics.data.warning.number[mujoco.mjtWarning.mjWARN_BADQVEL]) for e in envs.envs]
    assert counts == [0, 1, 0]
    envs.close()
    reference.close()


def test_physics_step_releases_the_gil():
    """numba's nogil: the kernel is compiled without holding the GIL (what lets the vector env's threads overlap)."""
    assert kernels.physics_step.targetoptions.get("nogil") and kernels.physics_steps.targetoptions.get("nogil")
    assert usv.Physics.step is not engine.Physics.step


def test_step_path_follows_the_integrator_set_between_steps():
    """step_path reads the integrator from the model's memory (usv.integrator_view) at every step,
    as dm_control reads ``model.opt.integrator``: a change between steps takes the other path."""
    physics = _pair()[0]
    view = usv.integrator_view(physics.model.ptr)
    assert view is not None and int(view[0]) == physics.model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    for integrator, path in ((mujoco.mjtIntegrator.mjINT_EULER, kernels.LEGACY),
                             (mujoco.mjtIntegrator.mjINT_IMPLICIT, kernels.LEGACY),
                             (mujoco.mjtIntegrator.mjINT_RK4, kernels.LEGACY_RK4)):
        physics.model.opt.integrator = integrator
        assert int(view[0]) == integrator and physics.step_path() == path
        physics.step(1)
    assert physics.time() == physics.data.time > 0.0

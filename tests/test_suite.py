"""The dm_control suite: invariants stated once and run over every task (after dm_control's suite_test).

Plus: the suite's physics is the simulator's (same MJCF and coupling -> the same trajectory),
copies and pickles keep the hydrodynamics, held inputs are sampled once per control step, the
Gymnasium registrations pass ``check_env``.
"""
import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: headless Mesa EGL

import pickle  # noqa: E402

import gymnasium  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402

from usv_mj import hydrodynamics as hd  # noqa: E402
from usv_mj import scene  # noqa: E402
from usv_mj import suite  # noqa: E402
from usv_mj.coupling import HydroCoupling  # noqa: E402
from usv_mj.environment import analytic  # noqa: E402
from usv_mj.suite import baselines, held, usv  # noqa: E402
import kinds  # noqa: E402
from kinds import CS2  # noqa: E402

_N_STEPS = 20          # control steps per invariant check (2 s of simulated time)
_ATOL_MATCH = 1e-9     # m, rad: the same model stepped by the same mj_step: round-off only
_ATOL_RK4 = 1e-6       # m, rad, m/s: RK4 at 0.01 s vs 0.001 s over 10 s (measured ~1e-9; h^4 scaling)
_NAMED_TYPES = {"body": "nbody", "joint": "njnt", "geom": "ngeom", "site": "nsite", "camera": "ncam",
                "light": "nlight", "actuator": "nu", "material": "nmat", "texture": "ntex"}


def _random_actions(env, seed, n=_N_STEPS):
    spec = env.action_spec()
    return np.random.RandomState(seed).uniform(spec.minimum, spec.maximum, (n, *spec.shape))


def _rollout(domain, task, seed):
    env = suite.load(domain, task, task_kwargs={"random": seed})
    steps = [env.reset()]
    for action in _random_actions(env, seed):
        steps.append(env.step(action))
    return env, steps


@pytest.fixture(scope="module", params=suite.ALL_TASKS, ids=lambda t: ".".join(t))
def rollout(request):
    domain, task = request.param
    return request.param, *_rollout(domain, task, seed=7)


def test_task_lists():
    assert set(suite.BENCHMARKING) <= set(suite.ALL_TASKS)
    for name in ("td1", "td2", "circle", "lemniscate"):
        assert ("track", name) in suite.ALL_TASKS
    for name in (("station_keeping", "calm"), ("station_keeping", "rough"), ("waypoints", "course"),
                 ("formation", "triangle")):
        assert name in suite.ALL_TASKS
    with pytest.raises(ValueError, match="track.nope: unknown task"):
        suite.load("track", "nope")


def test_deterministic_for_a_seed(rollout):
    (domain, task), _, steps = rollout
    _, again = _rollout(domain, task, seed=7)
    for a, b in zip(steps, again):
        assert a.reward == b.reward
        for key in a.observation:
            np.testing.assert_array_equal(a.observation[key], b.observation[key])


def test_observations_match_spec_are_finite_and_fresh(rollout):
    _, env, steps = rollout
    spec = env.observation_spec()
    for step in steps:
        assert list(step.observation) == list(spec)
        for key, value in step.observation.items():
            spec[key].validate(value)
            assert np.all(np.isfinite(value)), key
    for previous, step in zip(steps, steps[1:]):
        for key, value in step.observation.items():
            assert not np.shares_memory(value, previous.observation[key]), key
            for buffer in (env.physics.data.qpos, env.physics.data.qvel, env.physics.data.ctrl):
                assert not np.shares_memory(value, buffer), key


def test_rewards_in_unit_interval(rollout):
    _, _, steps = rollout
    rewards = np.array([s.reward for s in steps[1:]])
    assert np.all((rewards >= 0.0) & (rewards <= 1.0))


def test_initial_state_is_randomized(rollout):
    (domain, task), env, steps = rollout
    first = [suite.load(domain, task, task_kwargs={"random": seed}) for seed in (1, 2)]
    states = [(e.reset(), e.physics.data.qpos.copy())[1] for e in first]
    assert not np.array_equal(states[0], states[1])


def test_action_bounds_respected(rollout):
    _, env, _ = rollout
    spec = env.action_spec()
    np.testing.assert_array_equal(spec.minimum, -1.0)
    np.testing.assert_array_equal(spec.maximum, 1.0)
    env.reset()
    physics, agents = env.physics, env.task.agents
    for scale in (-3.0, -1.0, 1.0, 3.0):
        env.step(np.full(spec.shape, scale))
        for vessel in agents:
            lo, hi = physics.ctrl_range(vessel).T
            np.testing.assert_array_equal(physics.thrust(vessel), lo if scale < 0 else hi)


def test_every_mjcf_element_is_named(rollout):
    _, env, _ = rollout
    model = env.physics.model.ptr
    for kind, size in _NAMED_TYPES.items():
        count = getattr(model, size)
        for i in range(1, count) if kind == "body" else range(count):  # body 0 is the world
            assert getattr(model, kind)(i).name, f"unnamed {kind} {i}"


@pytest.mark.parametrize("camera", ["top", "chase"])
def test_render_is_not_blank(rollout, camera):
    _, env, _ = rollout
    frame = env.physics.render(120, 160, camera_id=camera)
    assert frame.shape == (120, 160, 3)
    assert frame.std() > 5.0  # a uniform (blank) frame has std 0


def _simulator_physics(timestep):
    """The simulator's physics (sim.py): build_scene, MjData, HydroCoupling, mj_step(nstep)."""
    vessel = kinds.scene_vessel("usv0", actuators="thrusters")
    model = scene.build_scene([vessel], timestep=timestep)
    data = mujoco.MjData(model)
    coupling = HydroCoupling(model, ["usv0"], [CS2.hull], [kinds.actuators_of(model, vessel)])
    return model, data, coupling


def test_suite_physics_matches_the_simulator():
    """Same MJCF + coupling + open-loop thrust, a disturbance and a current -> the same trajectory."""
    physics = usv.Physics.for_fleet(1)
    model, data, coupling = _simulator_physics(physics.model.opt.timestep)
    substeps = 10
    disturbance = analytic.sinusoids([0.02, 0.01, 0.005], [0.5, 0.3, 0.2])
    physics.set_disturbance([disturbance])
    coupling.set_disturbance([disturbance])
    thrust = np.array([2.0, 1.0, 0.1])  # N: port, stbd, bow
    for k in range(60):
        current = 0.05 * np.array([[np.cos(0.1 * k), np.sin(0.1 * k)]])  # held per control step
        physics.set_held_inputs(np.zeros((1, 3)), current)
        coupling.current[:] = current
        physics.data.ctrl[:] = thrust
        data.ctrl[:] = thrust
        physics.step(substeps)
        mujoco.mj_step(model, data, nstep=substeps)
        np.testing.assert_allclose(physics.data.qpos, data.qpos, rtol=0, atol=_ATOL_MATCH)
        np.testing.assert_allclose(physics.data.qvel, data.qvel, rtol=0, atol=_ATOL_MATCH)
    assert np.hypot(*data.qpos[:2]) > 0.5  # it moved: the comparison is not trivial


def test_physics_timestep_is_converged():
    """The suite's 0.01 s RK4 step against 0.001 s under the same random thrust sequence."""
    states = []
    for timestep in (0.01, 0.001):
        physics = usv.Physics.for_fleet(1, timestep=timestep)
        for action in np.random.RandomState(0).uniform(-1.0, 1.0, (100, 3)):
            physics.set_normalized_thrust("usv0", action)
            physics.step(int(round(0.1 / timestep)))
        states.append(np.concatenate([physics.data.qpos, physics.data.qvel]))
    np.testing.assert_allclose(states[0], states[1], rtol=0, atol=_ATOL_RK4)


def _trajectory(physics, n=30):
    physics.data.ctrl[:] = [3.0, 1.0, 0.1]
    out = []
    for _ in range(n):
        physics.step(10)
        out.append(np.concatenate([physics.data.qpos, physics.data.qvel]))
    return np.array(out)


def test_copies_and_pickles_keep_the_hydrodynamics():
    physics = usv.Physics.for_fleet(1)
    physics.set_disturbance([analytic.constant([0.0, 0.02, 0.0])])
    physics.set_held_inputs([[0.1, 0.0, 0.0]], [[0.02, -0.01]])
    clones = [physics.copy(), physics.copy(share_model=True), pickle.loads(pickle.dumps(physics))]
    assert clones[0].model.ptr is not physics.model.ptr and clones[1].coupling is physics.coupling
    reference = _trajectory(physics.copy())
    for clone in clones:
        np.testing.assert_array_equal(_trajectory(clone), reference)
    bare = usv.make_model(1)  # no coupling registered: rigid body only, no added mass or damping
    plain = mujoco.MjData(bare)
    plain.ctrl[:] = [3.0, 1.0, 0.1]
    mujoco.mj_step(bare, plain, nstep=300)
    bare_state = np.concatenate([plain.qpos, plain.qvel])
    assert np.abs(bare_state - reference[-1]).max() > 0.05  # the hydrodynamics matter here


def test_held_inputs_sampled_once_per_control_step(monkeypatch):
    """Once per control step: the compiled held inputs (usv_mj.suite.held.update, one call for all
    models) and, where they do not apply, each Python model."""
    env = suite.load("station_keeping", "rough", task_kwargs={"random": 0})
    env.reset()
    assert env.task._fields is not None  # the compiled path
    compiled = []
    update = held.update
    monkeypatch.setattr(held, "update", lambda *a: compiled.append(1) or update(*a))
    for _ in range(5):
        env.step(np.zeros(3))
    assert len(compiled) == 5
    env.task._fields = None  # the Python path (Environment.update)
    calls = []
    for model in env.task.environment:
        sample = getattr(model, "force", None) or model.velocity
        name = "force" if hasattr(model, "force") else "velocity"
        setattr(model, name, lambda *a, _f=sample, **k: calls.append(1) or _f(*a, **k))
    for _ in range(5):
        env.step(np.zeros(3))
    assert len(calls) == 5 * len(env.task.environment) and len(compiled) == 5


def test_ftfism_baseline_beats_random_on_station_keeping():
    returns = {}
    for name in ("ftfism_ftdo", "random"):
        env = suite.load("station_keeping", "calm", task_kwargs={"random": 3, "time_limit": 10.0})
        returns[name] = baselines.episode_return(env, baselines.make(name, env, seed=3))
    assert returns["ftfism_ftdo"] > returns["random"]


def test_allocation_gives_a_feasible_wrench_exactly():
    physics = usv.Physics.for_fleet(1)
    tau = np.array([1.5, 0.05, 0.1])  # N, N, N m: inside the thrusters' reach
    physics.set_normalized_thrust("usv0", usv.normalized_thrust(physics, "usv0", tau))
    np.testing.assert_allclose(physics.tau("usv0"), tau, rtol=0, atol=1e-9)


@pytest.mark.parametrize("domain_task", suite.ALL_TASKS, ids=lambda t: ".".join(t))
def test_gymnasium_registration_passes_check_env(domain_task):
    from usv_mj.suite import gym as suite_gym
    env = gymnasium.make(suite_gym.env_id(*domain_task))
    check_env(env.unwrapped, skip_render_check=True)
    observation, _ = env.reset(seed=4)
    assert env.observation_space.contains(observation)


@pytest.mark.parametrize("domain_task", suite.ALL_TASKS, ids=lambda t: ".".join(t))
def test_disturbance_estimate_is_a_task_option(domain_task):
    env = suite.load(*domain_task, task_kwargs={"random": 0, "disturbance_estimate": True})
    time_step = env.reset()
    for action in _random_actions(env, seed=0, n=3):
        time_step = env.step(action)
    estimate = time_step.observation["disturbance"]
    assert estimate.shape == (len(env.task.agents), 3) and np.all(np.isfinite(estimate))
    assert np.any(estimate != 0.0)  # the observer has been updated after each step


def test_visualize_reward_tints_the_agents_hulls():
    env = suite.load("track", "circle", task_kwargs={"random": 0}, visualize_reward=True)
    default = env.physics.named.model.mat_rgba["usv0_hull"].copy()
    env.reset()
    env.step(np.zeros(3))
    assert not np.array_equal(env.physics.named.model.mat_rgba["usv0_hull"], default)

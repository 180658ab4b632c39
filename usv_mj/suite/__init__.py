"""usv_mj's dm_control suite: USV tracking, station keeping, waypoints and formation tasks.

    from usv_mj import suite
    env = suite.load("track", "td1", task_kwargs={"random": 0})
    time_step = env.reset()

Domains (one module each; :mod:`usv_mj.suite.usv` holds the shared Physics and Task): ``track``
(td1, td2, circle, lemniscate), ``station_keeping`` (calm, rough), ``waypoints`` (course),
``formation`` (triangle), ``path`` (los_course, harbour). Gymnasium ids ``usv_mj/<domain>-<task>-v0`` are registered by
:mod:`usv_mj.suite.gym` (``gymnasium.make("usv_mj.suite.gym:usv_mj/track-td1-v0")`` imports it); the formation task is also a
PettingZoo ``ParallelEnv`` (:mod:`usv_mj.suite.multiagent`).

Headless by default: importing the suite chooses the offscreen GL backend (EGL, else OSMesa;
a ``MUJOCO_GL`` set by the user is respected) before ``dm_control`` is imported, so
``env.physics.render()`` works without a display (:func:`usv_mj.rendering.backend.ensure_headless`).
"""
from __future__ import annotations

from usv_mj.rendering import backend as _backend

_backend.ensure_headless()  # before dm_control is imported: it picks its renderer on import

import collections  # noqa: E402
import inspect  # noqa: E402

from usv_mj.suite import formation, path, station_keeping, track, waypoints  # noqa: E402

_DOMAINS = {name: module for name, module in locals().items()
            if inspect.ismodule(module) and hasattr(module, "SUITE")}


def _get_tasks(tag):
    """(domain name, task name) pairs with ``tag`` (all tasks for None), sorted by domain."""
    result = []
    for domain_name in sorted(_DOMAINS):
        tasks = _DOMAINS[domain_name].SUITE if tag is None else _DOMAINS[domain_name].SUITE.tagged(tag)
        result.extend((domain_name, task_name) for task_name in tasks.keys())
    return tuple(result)


def _get_tasks_by_domain(tasks):
    result = collections.defaultdict(list)
    for domain_name, task_name in tasks:
        result[domain_name].append(task_name)
    return {k: tuple(v) for k, v in result.items()}


ALL_TASKS = _get_tasks(tag=None)
BENCHMARKING = _get_tasks("benchmarking")
TASKS_BY_DOMAIN = _get_tasks_by_domain(ALL_TASKS)


def load(domain_name, task_name, task_kwargs=None, environment_kwargs=None, visualize_reward=False):
    """A ``dm_control.rl.control.Environment`` for the task (``task_kwargs``: ``random``,
    ``time_limit``, ``disturbance_estimate``; ``environment_kwargs``: passed to the Environment).
    ``visualize_reward`` tints the agents' hulls from orange to green with the reward."""
    if domain_name not in _DOMAINS:
        raise ValueError(f"domain {domain_name!r}: expected one of {', '.join(sorted(_DOMAINS))}")
    domain = _DOMAINS[domain_name]
    if task_name not in domain.SUITE:
        raise ValueError(f"{domain_name}.{task_name}: unknown task; expected one of {', '.join(domain.SUITE)}")
    kwargs = dict(task_kwargs or {})
    if environment_kwargs is not None:
        kwargs["environment_kwargs"] = environment_kwargs
    env = domain.SUITE[task_name](**kwargs)
    env.task.visualize_reward = visualize_reward
    return env

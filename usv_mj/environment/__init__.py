"""Disturbances acting on the hulls: the paper's analytic ones, current, wind and waves.

Every kind registers itself in :data:`usv_mj.registry.DISTURBANCES` with its typed spec, whose
class attribute ``effect`` says how it acts: ``"analytic"`` kinds (``none``, ``paper_leader``,
``paper_follower``, ``constant``, ``sinusoids``) build a :class:`HarmonicDisturbance` evaluated
exactly inside the MuJoCo callback (a vessel's analytic specs are summed); ``"current"`` enters the
hydrodynamics through the relative velocity; ``"force"`` kinds (``wind``, ``waves``) are body
forces sampled once per control period. Vessels whose field specs are equal share one model
instance (one sea), so a fleet sees the same gusts and waves at its own positions, each on its own
hull (:class:`HullGeometry`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from usv_mj.environment import analytic
from usv_mj.environment.hulls import HullGeometry
from usv_mj.registry import DISTURBANCES


__all__ = ["Environment", "HullGeometry", "build_environment", "parse_disturbances", "build"]

EFFECTS = ("analytic", "current", "force")


@dataclass
class Environment:
    """Per-vessel analytic disturbances plus shared current, wind and wave models."""

    harmonic: list
    currents: list = field(default_factory=list)   # (model, vessel indices)
    forces: list = field(default_factory=list)     # (model, vessel indices)

    def update(self, t, dt, eta, nu, coupling) -> None:
        """Refresh the current and the held body forces for the next control period."""
        if self.currents:
            coupling.current[:] = 0.0
            for model, index in self.currents:
                model.step(dt)
                coupling.current[index] += model.velocity(t, eta[index, :2])
        if self.forces:
            coupling.external_force[:] = 0.0
            for model, index in self.forces:
                model.step(dt)
                coupling.external_force[index] += model.force(t, eta[index], nu[index])


def parse_disturbances(value: Any, where: str) -> tuple:
    """A vessel's ``disturbance`` (one table or a list of tables) as a tuple of specs; the key path
    of a list item is ``where[j]``."""
    if isinstance(value, list):
        return tuple(DISTURBANCES.parse(v, f"{where}[{j}]") for j, v in enumerate(value))
    return (DISTURBANCES.parse(value, where),)


def _effect(spec) -> str:
    effect = getattr(type(spec), "effect", None)
    if effect not in EFFECTS:
        raise TypeError(f"disturbance kind {spec.kind!r}: effect = {effect!r}, expected one of {', '.join(EFFECTS)}")
    return effect


def _sum(items):
    items = [h for h in items if h is not None]
    if not items:
        return None
    if len(items) == 1:
        return items[0]
    return analytic.HarmonicDisturbance(
        offset=sum(h.offset for h in items), ramp=sum(h.ramp for h in items),
        amplitude=np.concatenate([h.amplitude for h in items], axis=1),
        omega=np.concatenate([h.omega for h in items], axis=1),
        phase=np.concatenate([h.phase for h in items], axis=1))


def build_environment(specs_per_vessel: Sequence[tuple], hulls: Sequence, rng: np.random.Generator) -> Environment:
    """The environment of n vessels: ``specs_per_vessel[i]`` are vessel i's disturbance specs,
    ``hulls[i]`` its geometry (``.wind``, ``.waves``).

    Analytic specs are built and summed per vessel; equal field specs share one model, built (and
    drawing from ``rng``) in the order of their first occurrence over vessels, then specs.
    """
    if len(hulls) != len(specs_per_vessel):
        raise ValueError(f"{len(hulls)} hulls for {len(specs_per_vessel)} vessels")
    harmonic, shared = [], {}
    for i, specs in enumerate(specs_per_vessel):
        parts = []
        for spec in specs:
            if _effect(spec) == "analytic":
                parts.append(DISTURBANCES.build(spec, n=1, rng=rng, hulls=(hulls[i],)))
            else:
                shared.setdefault(spec, []).append(i)
        harmonic.append(_sum(parts))
    env = Environment(harmonic)
    for spec, members in shared.items():
        model = DISTURBANCES.build(spec, n=len(members), rng=rng, hulls=[hulls[i] for i in members])
        (env.currents if _effect(spec) == "current" else env.forces).append((model, np.array(members)))
    return env

"""Disturbances acting on the hulls: the paper's analytic ones, current, wind and waves.

A vessel's ``disturbance`` is one spec or a list of them. Analytic kinds (``paper_leader``,
``paper_follower``, ``constant``, ``sinusoids``) become a :class:`HarmonicDisturbance` evaluated
exactly inside the MuJoCo callback. ``current`` enters the hydrodynamics through the relative
velocity; ``wind`` and ``waves`` are body forces sampled once per control period. Vessels whose
specs are identical share one model instance (one sea), so a fleet sees the same gusts and waves
at its own positions.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from usv_mj.environment import analytic

ANALYTIC_KINDS = ("none", "paper_leader", "paper_follower", "constant", "sinusoids")
FIELD_KINDS = ("current", "wind", "waves")


def _field_module(kind):
    from usv_mj.environment import current, waves, wind
    return {"current": current, "wind": wind, "waves": waves}[kind]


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


def analytic_disturbance(spec: dict, where: str) -> analytic.HarmonicDisturbance | None:
    kind = spec["kind"]
    if kind == "none":
        return None
    factory = getattr(analytic, kind)
    kwargs = {k: v for k, v in spec.items() if k != "kind"}
    try:
        return factory(**kwargs)
    except TypeError as exc:
        raise ValueError(f"{where}: {exc}") from None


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


def build(vessels: list[dict], fleet, rng: np.random.Generator) -> Environment:
    harmonic, shared = [], {}
    for i, v in enumerate(vessels):
        specs = v["disturbance"] if isinstance(v["disturbance"], list) else [v["disturbance"]]
        parts = []
        for j, spec in enumerate(specs):
            where = f"vessels[{i}].disturbance" + (f"[{j}]" if isinstance(v["disturbance"], list) else "")
            kind = spec.get("kind")
            if kind in ANALYTIC_KINDS:
                parts.append(analytic_disturbance(spec, where))
            elif kind in FIELD_KINDS:
                shared.setdefault(json.dumps(spec, sort_keys=True), (spec, where, []))[2].append(i)
            else:
                raise ValueError(f"{where}.kind = {kind!r}: expected one of {', '.join(ANALYTIC_KINDS + FIELD_KINDS)}")
        harmonic.append(_sum(parts))
    env = Environment(harmonic)
    for spec, where, members in shared.values():
        try:
            model = _field_module(spec["kind"]).make_disturbance(spec, len(members), rng)
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None
        (env.currents if spec["kind"] == "current" else env.forces).append((model, np.array(members)))
    return env

"""The composition root: a typed :class:`~usv_mj.scenario.Scenario` (plus :class:`Overrides`) ->
every component of a run, built once, in one place.

    plant       the MuJoCo scene of every vessel and obstacle, its data, the hydrodynamic coupling
    environment analytic disturbances (in the callback), current, wind and waves
    references  per-vessel guidance, formation slots (reference or measured leader)
    groups      observer + controller per group of vessels that share specs and hull
    actuation   generalized-force limits, thruster allocation and propeller dynamics
    sensors     noise, bias, latency per vessel

:class:`usv_mj.sim.Simulation` only steps and runs what :func:`compose` returns. Front ends
(``compare``, ``sweep``, the suite) change a run by passing a different scenario (typed specs are
frozen: ``scenario.with_vessels(...)``) or :class:`Overrides` -- never by modifying what was built.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from usv_mj import hydrodynamics as hd
from usv_mj.environment import Environment, build_environment
from usv_mj.formation import Formation, build_formation, reference_pairs
from usv_mj.plant import Plant, build_plant
from usv_mj.registry import ACTUATORS, CONTROLLERS, OBSERVERS, REFERENCES, SENSORS
from usv_mj.scenario import Scenario

__all__ = ["Overrides", "Group", "Plant", "Timing", "Composition", "compose", "TimeShifted"]


@dataclass(frozen=True)
class Overrides:
    """What a front end changes about a run without editing its scenario.

    ``seed`` replaces ``simulation.seed``; ``law_hulls`` maps a vessel's name to the hull
    parameters its observer and controller assume (model errors: the plant keeps the true hull);
    ``time_shift`` maps a vessel's name to a shift [s] of its reference, eta_d(t + shift).
    """

    seed: int | None = None
    law_hulls: Mapping[str, hd.HullParams] = field(default_factory=dict)
    time_shift: Mapping[str, float] = field(default_factory=dict)


@dataclass
class Group:
    """Vessels (indices into the fleet) that share one observer and one controller object."""

    index: np.ndarray
    observer: object
    controller: object  # commands = "tau" (the default) or "actuators" (written to ctrl directly)


@dataclass(frozen=True)
class Timing:
    """Physics step, control period and log stride of a run."""

    timestep: float
    control_dt: float
    substeps: int    # physics steps per control period
    log_every: int   # control periods per log record

    @classmethod
    def of(cls, simulation) -> "Timing":
        control_dt = 1.0 / simulation.control_hz
        return cls(simulation.timestep, control_dt, int(round(control_dt / simulation.timestep)),
                   max(1, int(round(simulation.control_hz / simulation.log_rate))))


@dataclass
class Composition:
    """Everything a run needs, built by :func:`compose`."""

    scenario: Scenario
    seed: int
    rng: np.random.Generator
    timing: Timing
    plant: Plant
    environment: Environment
    formation: Formation | None
    references: list[tuple[object, np.ndarray]]  # (reference, vessel indices)
    groups: list[Group]
    generalized: np.ndarray                       # vessel indices on generalized-force motors
    generalized_limits: np.ndarray | None         # (len(generalized), 3) [N, N, N m] or None
    thrusters: list[tuple[int, np.ndarray, object]]  # (vessel index, its ctrl ids, drive(tau, dt) -> ctrl)
    sensors: list[object | None]


def compose(scenario: Scenario, overrides: Overrides | None = None) -> Composition:
    """Build every component of ``scenario`` (see the module doc); raises ``ValueError`` for
    combinations only a built model can refuse."""
    overrides = overrides or Overrides()
    seed = scenario.simulation.seed if overrides.seed is None else overrides.seed
    rng = np.random.default_rng(seed)
    timing = Timing.of(scenario.simulation)
    generalized = np.array([i for i, v in enumerate(scenario.vessels) if v.actuators.kind == "generalized"],
                           dtype=np.int64)
    plant = build_plant(scenario, generalized)
    environment = build_environment([v.disturbance for v in scenario.vessels],
                                    [v.definition for v in scenario.vessels], rng)
    plant.set_disturbance(environment.harmonic)
    own = [None if v.reference is None else REFERENCES.build(v.reference) for v in scenario.vessels]
    own = [r.bind(i) if hasattr(r, "bind") else r for i, r in enumerate(own)]  # guidance of the measured vessel i
    vessels = scenario.vessels
    formation = build_formation(scenario.formation, scenario.vessel_names, own, eta0=[v.eta0 for v in vessels],
                                nu0=[v.nu0 for v in vessels], hulls=[v.hull for v in vessels])
    return Composition(
        scenario=scenario, seed=seed, rng=rng, timing=timing, plant=plant, environment=environment,
        formation=formation, references=_shifted(reference_pairs(own, formation), scenario.vessel_names, overrides),
        groups=_groups(scenario, overrides, timing),
        generalized=generalized, generalized_limits=_limits(scenario, generalized),
        thrusters=_thrusters(scenario, plant), sensors=_sensors(scenario, rng))


def _shifted(pairs, names, overrides: Overrides) -> list[tuple[object, np.ndarray]]:
    """The (reference, vessel indices) pairs with ``overrides.time_shift`` applied."""
    shift = overrides.time_shift
    return [(TimeShifted(ref, shift[names[index[0]]]) if names[index[0]] in shift else ref, index)
            for ref, index in pairs]


def _groups(scenario: Scenario, overrides: Overrides, timing: Timing) -> list[Group]:
    """One group per distinct (observer, controller, hull), in order of first occurrence."""
    members: dict[tuple, list[int]] = {}
    for i, v in enumerate(scenario.vessels):
        hull = v.hull if isinstance(v.hull, hd.HullParams) else ("6-DOF", v.model)  # an OtterModel holds arrays
        members.setdefault((v.observer, v.controller, hull), []).append(i)
    groups = []
    for (observer, controller, _), index in members.items():
        law_hulls = tuple(overrides.law_hulls.get(scenario.vessels[i].name, scenario.vessels[i].hull) for i in index)
        if not isinstance(law_hulls[0], hd.HullParams):  # 6-DOF: laws that need no hull (scenario.py checks)
            _check_six_dof(scenario.vessels[index[0]], observer, controller)
            context = dict(dt=timing.control_dt, params=None, n=len(index))
            groups.append(Group(np.array(index), _NoObserver(len(index)), CONTROLLERS.build(controller, **context)))
            continue
        context = dict(dt=timing.control_dt, params=hd.FleetParams(law_hulls), n=len(index))
        groups.append(Group(np.array(index), OBSERVERS.build(observer, **context),
                            CONTROLLERS.build(controller, **context)))
    return groups


def _check_six_dof(vessel, observer, controller) -> None:
    """What scenario.py refuses at load, again for scenarios made in Python (``compare.variant``)."""
    dynamics = vessel.definition.dynamics
    if dynamics not in getattr(type(controller), "vessel_dynamics", ("planar_3dof",)) or observer.kind != "none":
        raise ValueError(f"vessel {vessel.name!r} ({dynamics}): controller {controller.kind!r} with observer "
                         f"{observer.kind!r}: expected a controller that runs on it (heading_autopilot, open_loop) "
                         "and observer 'none'")


def _limits(scenario: Scenario, generalized: np.ndarray) -> np.ndarray | None:
    limits = [scenario.vessels[i].actuators.limits for i in generalized]
    if all(lim is None for lim in limits):
        return None
    return np.array([np.inf * np.ones(3) if lim is None else lim for lim in limits], dtype=float)


def _thrusters(scenario: Scenario, plant: Plant) -> list[tuple[int, np.ndarray, object]]:
    """(vessel index, its ctrl ids, drive) for every vessel on thrusters (the drive allocates on the
    model's own B) or propellers, unless its controller commands the actuators itself."""
    return [(i, plant.vessel_actuators[i], ACTUATORS.build(v.actuators, vessel=v.definition).drive(plant.bmat[i]))
            for i, v in enumerate(scenario.vessels) if v.actuators.kind in ("thrusters", "propellers")
            and getattr(v.controller, "commands", "tau") == "tau"]


def _sensors(scenario: Scenario, rng: np.random.Generator) -> list[object | None]:
    if not any(v.sensors is not None for v in scenario.vessels):
        return [None] * len(scenario.vessels)
    return [None if v.sensors is None else SENSORS.build(v.sensors, n=1, rng=rng) for v in scenario.vessels]


class TimeShifted:
    """A reference sampled ``shift`` seconds ahead: eta_d(t + shift)."""

    def __init__(self, inner, shift: float):
        if not getattr(inner, "precomputable", True):
            raise ValueError("reference.time_shift: a measured (formation) reference cannot be shifted in time")
        self.inner, self.shift, self.precomputable = inner, shift, True

    def sample(self, t):
        return self.inner.sample(t + self.shift)


class _NoObserver:
    """Delta_hat = 0 for a group of 6-DOF vessels (observer ``none``; the others need a planar hull)."""

    name = "none"

    def __init__(self, n: int):
        self.delta_hat, self.internals = np.zeros((n, 3)), {}

    def reset(self, t, eta, nu) -> None:
        pass

    def update(self, t, eta, nu, tau) -> np.ndarray:
        return self.delta_hat
